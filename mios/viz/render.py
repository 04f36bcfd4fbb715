"""``mios render``: an MP4 (or GIF) of a recorded or finished task with MuJoCo's offscreen renderer.

The scene is rebuilt from the recording (scene, parameters, seed); each video frame sets the
simulation's ``qpos`` from the nearest ``/mios/qpos`` sample (recorded at 100 Hz) and renders it
from a fixed camera. A finished task that was not recorded is re-simulated from the start record
the daemon kept in memory (:func:`render_task`, :mod:`mios.viz.resim`), its qpos sampled at
100 Hz the same way. Headless machines render with EGL (``MUJOCO_GL=egl``, the default set here
when no display is present) or OSMesa.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from mios.errors import ValidationError
from mios.viz.channels import QPOS_TOPIC

QPOS_EVERY = 10  # a re-simulation samples qpos every 10 cycles (100 Hz, as recordings do)
CAMERA = {"lookat": (0.45, 0.0, 0.2), "distance": 1.5, "azimuth": 150.0, "elevation": -25.0}


def _gl_backend() -> None:
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


def _check(out: str | os.PathLike[str], fps: int, width: int, height: int, speed: float) -> Path:
    if fps <= 0 or not 16 <= width <= 4096 or not 16 <= height <= 4096 or speed <= 0:
        raise ValidationError("render", "fps > 0, 16 ≤ width, height ≤ 4096 and speed > 0 are required")
    path = Path(out)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise ValidationError("out", f"unsupported video type {path.suffix!r}", valid=[".mp4", ".gif"])
    return path


def render(
    recording: str | os.PathLike[str],
    out: str | os.PathLike[str],
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    speed: float = 1.0,
) -> dict[str, Any]:
    """Render ``recording`` to ``out`` (.mp4 or .gif); returns ``{path, frames, fps, duration_s,
    width, height, render_s}``. ``speed`` > 1 plays faster than robot time."""
    path = _check(out, fps, width, height, speed)
    from mios.viz.reading import load

    rec = load(recording, topics=(QPOS_TOPIC,))
    samples = rec.messages.get(QPOS_TOPIC, [])
    if not samples:
        raise ValidationError("recording", f"{recording} has no {QPOS_TOPIC} samples to render")
    t = np.array([m.log_time_ns for m in samples]) * 1e-9
    qpos = np.array([m.data["qpos"] for m in samples])
    from mios.viz.scene_build import body_for

    return render_qpos(body_for(rec.task).model, t, qpos, path, fps, width, height, speed)


def render_task(
    seed: Any,
    out: str | os.PathLike[str],
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    speed: float = 1.0,
    result: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Re-simulate a task from its start seed (:class:`~mios.viz.seed.StartSeed`, e.g. from the
    daemon's memory) and render it like a recording; the answer adds ``source: "resimulated"``,
    ``cycles``, ``success``, ``resim_s``, ``notes`` and, given the daemon's TaskResult,
    ``agreement`` (:func:`mios.viz.resim.compare_result`). A task the result says was stopped is
    re-run up to its duration and stopped there."""
    import time

    from mios.viz.resim import compare_result, rebuild, resimulate

    path = _check(out, fps, width, height, speed)
    t0 = time.perf_counter()
    stopped = result is not None and result.get("state") == "stopped"
    # a task stopped by request ends where the daemon stopped it (its result's duration)
    sim = resimulate(seed, QPOS_EVERY, float(result["duration"]) if result and stopped else None)
    resim_s = time.perf_counter() - t0
    if len(sim.qpos_t_s) == 0:
        raise ValidationError("task_uuid", "the re-simulated task ran no cycle: nothing to render")
    model = rebuild(seed).model  # a model of its own: the renderer may tune its lights
    info = render_qpos(model, sim.qpos_t_s, sim.qpos, path, fps, width, height, speed)
    info |= {"source": "resimulated", "cycles": len(sim.t_s), "success": sim.success,
             "resim_s": resim_s, "notes": list(sim.notes)}  # fmt: skip
    if result is not None:
        info["agreement"] = compare_result(sim, result)
    return info


def render_qpos(
    model: Any,
    t: np.ndarray,
    qpos: np.ndarray,
    out: Path,
    fps: int,
    width: int,
    height: int,
    speed: float,
) -> dict[str, Any]:
    """Frames of ``qpos`` samples at times ``t`` (s), the nearest sample at or after each frame."""
    import time

    _gl_backend()
    import imageio.v2 as imageio
    import mujoco

    if qpos.shape[1] != model.nq:
        raise ValidationError("recording", f"qpos has {qpos.shape[1]} values, the rebuilt scene {model.nq}")
    data = mujoco.MjData(model)
    model.vis.headlight.ambient[:] = (0.45, 0.45, 0.45)  # the scenes carry no lights of their own
    model.vis.headlight.diffuse[:] = (0.65, 0.65, 0.65)
    model.vis.headlight.specular[:] = (0.2, 0.2, 0.2)
    n = int(np.floor((t[-1] - t[0]) / speed * fps)) + 1
    cam = mujoco.MjvCamera()
    cam.lookat[:] = CAMERA["lookat"]
    cam.distance, cam.azimuth, cam.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
    out.parent.mkdir(parents=True, exist_ok=True)
    kw: dict[str, Any] = {"fps": fps}
    if out.suffix.lower() == ".mp4":
        kw.update(codec="libx264", quality=7, macro_block_size=8)
    t0 = time.perf_counter()
    with mujoco.Renderer(model, height, width) as renderer, imageio.get_writer(str(out), **kw) as writer:
        for k in range(n):
            tk = t[0] + k * speed / fps
            i = min(int(np.searchsorted(t, tk)), len(t) - 1)
            data.qpos[:] = qpos[i]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera=cam)
            writer.append_data(renderer.render())  # type: ignore[attr-defined]
    return {
        "path": str(out),
        "frames": n,
        "fps": fps,
        "duration_s": n / fps,
        "width": width,
        "height": height,
        "render_s": time.perf_counter() - t0,
    }
