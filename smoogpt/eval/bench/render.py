"""`bench render`: rendering frames per second on this machine (a synthetic walk, alone and
with H.264 encoding), for docs/NOTES and the app's expectations."""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

from smoogpt import skeleton as sk

DEFAULT_SIZE = (640, 480)


def benchmark_render(size: tuple[int, int] = DEFAULT_SIZE, seconds: float = 6.0, repeats: int = 2,
                     processes: int = 2) -> dict:
    """Frames per second for rendering a synthetic walk, alone and with H.264 encoding, in
    this process; and the video through `processes` render processes (the app's path:
    segments rendered at once, then joined), alternated with the in-process video.

    The first call of each path makes its renderers (context, shaders, framebuffers) and is
    not timed, as the app keeps its renderers alive; each timed call still builds its
    camera and floor tables.

    Returns:
        a JSON-ready dict (see the keys below); fps values are the best of `repeats`.
    """
    from smoogpt.render import ensure_platform, render_frames, render_video, skeleton_video, synthetic_walk

    frames = max(1, int(round(seconds * sk.FPS)))
    joints = synthetic_walk(frames)
    gl_platform = ensure_platform()
    start = time.perf_counter()
    render_frames(joints[:1], size=size)   # pays for the pyrender import and shader compilation
    first_call = time.perf_counter() - start
    render_times, video_times, render_cpu = [], [], []
    with tempfile.TemporaryDirectory() as folder:
        video = Path(folder) / "bench.mp4"
        render_video(joints[:2], video, size=size)   # the encoder's first start, untimed
        for _ in range(max(1, repeats)):
            start, cpu = time.perf_counter(), time.process_time()
            render_frames(joints, size=size)
            render_times.append(time.perf_counter() - start)
            render_cpu.append(time.process_time() - cpu)
            start = time.perf_counter()
            render_video(joints, video, size=size)
            video_times.append(time.perf_counter() - start)
        video_bytes = video.stat().st_size
        process_times = []
        if processes > 0:
            from smoogpt.render.workers import RenderWorkers

            workers = RenderWorkers(processes)
            try:
                workers.warm_up(size)
                for _ in range(max(1, repeats)):
                    workers.install()
                    start = time.perf_counter()
                    render_video(joints, video, size=size)
                    process_times.append(time.perf_counter() - start)
                    skeleton_video.set_video_pool(None)
                    start = time.perf_counter()
                    render_video(joints, video, size=size)   # in-process again, alternated
                    video_times.append(time.perf_counter() - start)
            finally:
                workers.close()
    return {
        "benchmark": "render",
        "platform": gl_platform,
        "size": list(size),
        "frames": frames,
        "clip_seconds": frames / sk.FPS,
        "render_fps": frames / min(render_times),
        "render_encode_fps": frames / min(video_times),
        "render_seconds": render_times,
        "render_encode_seconds": video_times,
        "processes": processes,
        "processes_render_encode_fps": frames / min(process_times) if process_times else None,
        "processes_render_encode_seconds": process_times,
        # CPU seconds of this process (all its threads, llvmpipe's included) per rendered
        # frame: less sensitive than fps to other jobs sharing the cores.
        "render_cpu_ms_per_frame": 1000.0 * min(render_cpu) / frames,
        "first_call_seconds": first_call,
        "video_bytes": video_bytes,
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
