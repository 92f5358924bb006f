"""What a running test has committed to its bag so far, read from outside (tests only)."""

from __future__ import annotations

from pathlib import Path


def committed(bag: Path, topic: str) -> int:
    """Messages of ``topic`` committed so far (0 before the first commit): in the sqlite3 bag ``bag`` (a
    recorder's), or, while ``rtht run``'s test runs, in the parts of it each process writes
    (``<bag>.parts/*/``, :mod:`rtht_common.bagfile`)."""
    import sqlite3

    databases = [*bag.glob('*.db3'), *bag.with_name(f'{bag.name}.parts').glob('*/*.db3')]
    total = 0
    for database in databases:
        try:
            with sqlite3.connect(f'file:{database}?mode=ro', uri=True, timeout=5.0) as connection:
                row = connection.execute('SELECT COUNT(*) FROM messages JOIN topics ON messages.topic_id = topics.id '
                                         'WHERE topics.name LIKE ?', (f'%{topic}',)).fetchone()
        except sqlite3.Error:  # the schema is not written yet
            continue
        total += int(row[0])
    return total
