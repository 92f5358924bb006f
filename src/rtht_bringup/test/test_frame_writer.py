"""The composed loop's frames to its publisher process: batched, in order, never blocking the clock."""

from __future__ import annotations

import os

import pytest

from rtht_bringup.composed import FrameWriter


def _read_all(fd: int) -> bytes:
    os.set_blocking(fd, False)
    data = b''
    while True:
        try:
            chunk = os.read(fd, 1 << 20)
        except BlockingIOError:
            return data
        if not chunk:
            return data
        data += chunk


def test_frames_go_out_a_batch_at_a_time_in_order_and_flush_sends_the_rest() -> None:
    read_fd, write_fd = os.pipe()
    writer = FrameWriter(write_fd, batch=4)
    frames = [bytes([65 + k]) * 10 for k in range(10)]
    try:
        for k, frame in enumerate(frames[:3]):
            writer.send(frame)
            assert writer.backlog == k + 1  # fewer than a batch: nothing written yet
        assert _read_all(read_fd) == b''
        writer.send(frames[3])
        assert writer.backlog == 0 and _read_all(read_fd) == b''.join(frames[:4])
        for frame in frames[4:]:
            writer.send(frame)
        writer.flush()
        assert writer.backlog == 0 and _read_all(read_fd) == b''.join(frames[4:])
    finally:
        writer.close()
        os.close(read_fd)


def test_a_full_pipe_keeps_the_frames_waiting_and_a_blocking_flush_delivers_every_byte() -> None:
    import threading

    read_fd, write_fd = os.pipe()
    writer = FrameWriter(write_fd, batch=8)
    frame = bytes(range(155))
    count = 30_000  # 4.6 MB: far more than a pipe holds
    for _ in range(count):
        writer.send(frame)  # never blocks: what the pipe refuses waits in memory
    assert writer.backlog > 0
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(_drain(read_fd)))
    reader.start()
    writer.close()  # a blocking flush, then the end of the pipe
    reader.join(timeout=30.0)
    assert got and got[0] == frame * count


def _drain(fd: int) -> bytes:
    chunks = []
    while chunk := os.read(fd, 1 << 16):
        chunks.append(chunk)
    os.close(fd)
    return b''.join(chunks)


def test_a_batch_below_one_frame_is_refused() -> None:
    read_fd, write_fd = os.pipe()
    try:
        with pytest.raises(ValueError, match='batch must be >= 1 frame'):
            FrameWriter(write_fd, batch=0)
    finally:
        os.close(read_fd)
        os.close(write_fd)
