"""Render processes: skeleton videos rendered in parallel over the cores.

One process renders one video at about one core (llvmpipe asked for no helper threads,
whose hand-offs cost more than they gain when the cores are shared). `RenderWorkers` keeps
N such processes alive (each with its own EGL display and renderers, so the EGL
one-thread rule and pyrender's display teardown never cross processes, and no GIL is
shared with the app) and

- splits one video into N consecutive segments rendered at the same time, then joins them
  without re-encoding (ffmpeg's concat demuxer, `-c copy`, faststart), so one user's video
  uses both cores;
- serves requests first come, first served: segments queue in order, so several users'
  videos share the processes instead of waiting for one render thread; with jobs already
  waiting (every process busy) a video is not split, which saves the second segment's
  set-up, encoder start and the join;
- draws filmstrips (`filmstrip.FilmstripRequest`) in the same queue, so the app process
  keeps its cores for the short stages.

The workers run at the render niceness (`skeleton_video.RENDER_NICENESS`), behind the
app's short stages. Each is a `python -m smoogpt.render.workers` child that reads
pickled `VideoRequest`s and `FilmstripRequest`s on stdin and answers on a private pipe
(our own trusted data, local only).

    from smoogpt.render.workers import RenderWorkers
    workers = RenderWorkers(processes=2).install()   # render_video, render_side_by_side, filmstrip_png
    ...
    workers.close()
"""

from __future__ import annotations

import atexit
import dataclasses
import logging
import os
import pickle
import queue
import struct
import subprocess
import sys
import tempfile
import threading
from concurrent.futures import Future
from pathlib import Path

from smoogpt.render import skeleton_video
from smoogpt.render.filmstrip import FilmstripRequest, write_filmstrip_request
from smoogpt.render.skeleton_video import VideoRequest

logger = logging.getLogger(__name__)

# Shorter segments are not worth a second process (each pays for its camera and floor set-up).
MIN_SEGMENT_FRAMES = 40
_HEADER = struct.Struct("<Q")
_STOP = None


def _send(stream, message: object) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream) -> object:
    header = stream.read(_HEADER.size)
    if len(header) < _HEADER.size:
        raise EOFError("the render process closed its pipe")
    (length,) = _HEADER.unpack(header)
    data = stream.read(length)
    if len(data) < length:
        raise EOFError("the render process closed its pipe mid-answer")
    return pickle.loads(data)


class _Worker:
    """One render process and the thread that feeds it jobs from the shared queue."""

    def __init__(self, index: int, jobs: queue.Queue, niceness: int):
        self.index = index
        self._jobs = jobs
        self._niceness = niceness
        self._process: subprocess.Popen | None = None
        self._answers = None
        self._thread = threading.Thread(target=self._serve, name=f"smoogpt-render-worker-{index}", daemon=True)
        self._thread.start()

    def _start(self) -> None:
        read_end, write_end = os.pipe()
        env = {**os.environ, "SMOOGPT_RENDER_ANSWER_FD": str(write_end)}
        env.setdefault("LP_NUM_THREADS", "0")
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env["SMOOGPT_RENDER_NICENESS"] = str(self._niceness)
        self._process = subprocess.Popen([sys.executable, "-m", "smoogpt.render.workers"], stdin=subprocess.PIPE,
                                         env=env, pass_fds=(write_end,))
        os.close(write_end)
        self._answers = os.fdopen(read_end, "rb")

    def _stop_process(self) -> None:
        if self._process is None:
            return
        try:
            _send(self._process.stdin, _STOP)
            self._process.stdin.close()
            self._process.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired, ValueError):
            self._process.kill()
            self._process.wait()
        self._answers.close()
        self._process = self._answers = None

    def _serve(self) -> None:
        while True:
            item = self._jobs.get()
            if item is _STOP:
                self._stop_process()
                return
            request, future = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                if self._process is None or self._process.poll() is not None:
                    self._start()
                _send(self._process.stdin, request)
                ok, value = _receive(self._answers)
            except (OSError, EOFError) as error:   # the process died: start a fresh one for the next job
                if self._process is not None:
                    self._process.kill()
                    self._process.wait()
                    self._answers.close()
                    self._process = self._answers = None
                future.set_exception(RuntimeError(f"render process {self.index} failed: {error}"))
                continue
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)


class RenderWorkers:
    """`processes` render processes serving videos first come, first served (see the module docstring)."""

    def __init__(self, processes: int = 2, niceness: int = skeleton_video.RENDER_NICENESS):
        if processes < 1:
            raise ValueError(f"processes must be at least 1; got {processes}")
        self.processes = processes
        self._jobs: queue.Queue = queue.Queue()
        self._workers = [_Worker(i, self._jobs, niceness) for i in range(processes)]
        self._closed = False
        self._in_flight = 0          # jobs submitted and not finished
        self._count_lock = threading.Lock()

    def install(self) -> RenderWorkers:
        """Make render_video and render_side_by_side use these processes; returns self."""
        skeleton_video.set_video_pool(self)
        return self

    def warm_up(self, size: tuple[int, int] = (512, 384)) -> None:
        """Start every process and make its renderer for `size` (shaders, framebuffers),
        so the first real video does not pay for it. Blocks until all are ready."""
        from smoogpt.render.synthetic import synthetic_walk

        joints = skeleton_video.geometry.validate_joints(synthetic_walk(2))
        with tempfile.TemporaryDirectory(prefix="smoogpt_warm_") as folder:
            futures = [self._submit(VideoRequest((joints,), None, Path(folder) / f"warm{i}.mp4", tuple(size),
                                                 float(skeleton_video.FPS), True, None,
                                                 skeleton_video.RenderConfig(), False))
                       for i in range(self.processes)]
            for future in futures:
                future.result()

    def _submit(self, request: VideoRequest) -> Future:
        if self._closed:
            raise RuntimeError("the render processes were closed")
        future: Future = Future()
        with self._count_lock:
            self._in_flight += 1
        future.add_done_callback(self._finished)
        self._jobs.put((request, future))
        return future

    def _finished(self, _future: Future) -> None:
        with self._count_lock:
            self._in_flight -= 1

    def backlog(self) -> int:
        """Jobs waiting for a free process (submitted ones beyond those the processes are drawing)."""
        with self._count_lock:
            return max(0, self._in_flight - self.processes)

    def segments(self, frames: int) -> list[tuple[int, int]]:
        """[start, stop) frame ranges, one per process, at least MIN_SEGMENT_FRAMES long."""
        count = max(1, min(self.processes, frames // MIN_SEGMENT_FRAMES))
        bounds = [round(k * frames / count) for k in range(count + 1)]
        return list(zip(bounds[:-1], bounds[1:]))

    def write_video(self, request: VideoRequest) -> Path:
        """The whole video at request.path: its segments rendered in parallel, then joined.
        With jobs already waiting for a process (several users at once) it is not split: every
        process is busy anyway, and a segment costs its own camera, floor and encoder set-up
        and the join."""
        parts = self.segments(request.frames) if self.backlog() == 0 else [(0, request.frames)]
        if len(parts) == 1:
            return self._submit(request).result()
        path = Path(request.path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".smoogpt_segments_", dir=path.parent) as folder:
            futures = [self._submit(dataclasses.replace(request, path=Path(folder) / f"part{k}.mp4", start=a, stop=b))
                       for k, (a, b) in enumerate(parts)]
            files = [future.result() for future in futures]
            join_segments(files, path)
        return path

    def write_filmstrip(self, request) -> Path:
        """A `filmstrip.FilmstripRequest` drawn by the next free process (first come, first served)."""
        return self._submit(request).result()

    def close(self) -> None:
        """Stop the processes (after the jobs already queued); render_video renders in-process again."""
        if self._closed:
            return
        self._closed = True
        if skeleton_video._video_pool is self:
            skeleton_video.set_video_pool(None)
        for _ in self._workers:
            self._jobs.put(_STOP)
        for worker in self._workers:
            worker.join(timeout=30)


# The process-wide pool of `start_render_workers` (one per process, however many apps are built).
_shared: RenderWorkers | None = None
_shared_lock = threading.Lock()
PROCESSES_ENV = "SMOOGPT_RENDER_PROCESSES"


def default_processes() -> int:
    """$SMOOGPT_RENDER_PROCESSES, else the CPU count (at most 4)."""
    return int(os.environ.get(PROCESSES_ENV, min(4, os.cpu_count() or 1)))


def start_render_workers(processes: int | None = None, warm_size: tuple[int, int] | None = (512, 384)):
    """The process-wide render processes, installed for render_video (made on the first call;
    later calls return the same pool). `processes` defaults to $SMOOGPT_RENDER_PROCESSES or
    the CPU count (at most 4); 0 keeps rendering in this process and returns None. The
    processes warm up in a background thread (`warm_size`: the renderer they make first)."""
    global _shared
    if processes is None:
        processes = default_processes()
    if processes <= 0:
        return None
    with _shared_lock:
        if _shared is None:
            _shared = RenderWorkers(processes).install()
            atexit.register(_shared.close)   # the processes finish what is queued and stop with the app
            if warm_size is not None:
                def warm():
                    try:
                        _shared.warm_up(warm_size)
                    except Exception:  # the first real video will start them again and say why
                        logger.warning("render processes did not warm up", exc_info=True)
                threading.Thread(target=warm, name="smoogpt-render-warm-up", daemon=True).start()
        return _shared


def join_segments(files: list[Path], path: Path) -> Path:
    """Concatenate H.264 MP4 segments of one encoder setting into `path` without re-encoding
    (faststart; the file appears only when complete)."""
    import imageio_ffmpeg

    path = Path(path)
    listing = path.with_name(path.stem + ".segments.txt")
    partial = path.with_name(path.stem + ".partial" + path.suffix)
    listing.write_text("".join(f"file '{Path(f).resolve()}'\n" for f in files), encoding="utf-8")
    try:
        subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "concat", "-safe", "0",
                        "-i", str(listing), "-c", "copy", "-movflags", "+faststart", "-f", "mp4", str(partial)],
                       check=True, stdin=subprocess.DEVNULL, capture_output=True)
        os.replace(partial, path)
    except subprocess.CalledProcessError as error:
        partial.unlink(missing_ok=True)
        raise RuntimeError(f"joining video segments failed: {error.stderr.decode(errors='replace')[-500:]}") from None
    finally:
        listing.unlink(missing_ok=True)
    return path


def _worker_main() -> None:
    """A render process: answer VideoRequests from stdin until told to stop."""
    answers = os.fdopen(int(os.environ["SMOOGPT_RENDER_ANSWER_FD"]), "wb")
    requests = sys.stdin.buffer
    # The render thread lowers its own priority (SMOOGPT_RENDER_NICENESS, set by the parent).
    while True:
        try:
            request = _receive(requests)
        except EOFError:
            return
        if request is _STOP:
            return
        try:
            if isinstance(request, FilmstripRequest):
                answer = (True, write_filmstrip_request(request))
            else:
                answer = (True, skeleton_video.write_video_request(request))
        except Exception as error:  # handed back to the caller, who raises it
            answer = (False, error)
        try:
            _send(answers, answer)
        except BrokenPipeError:   # the app is gone (it exited mid-render): nobody to answer
            return


if __name__ == "__main__":
    _worker_main()
