"""What a running recorder has committed to its sqlite3 bag, read from outside (tests only)."""

from __future__ import annotations

from pathlib import Path


def committed(bag: Path, topic: str) -> int:
    """Messages of ``topic`` the recorder has committed to its sqlite3 bag so far (0 before the first commit)."""
    import sqlite3

    databases = list(bag.glob('*.db3'))
    if not databases:
        return 0
    try:
        with sqlite3.connect(f'file:{databases[0]}?mode=ro', uri=True, timeout=5.0) as connection:
            row = connection.execute('SELECT COUNT(*) FROM messages JOIN topics ON messages.topic_id = topics.id '
                                     'WHERE topics.name LIKE ?', (f'%{topic}',)).fetchone()
    except sqlite3.Error:  # the schema is not written yet
        return 0
    return int(row[0])
