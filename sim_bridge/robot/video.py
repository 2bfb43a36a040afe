"""``--video``: DIR/run.mp4 from recorded frames, offscreen, with a tracking camera.

Rendering uses recorded :class:`~sim_bridge.robot.sim.Frame` s (qpos + pendulum pivot
pose, kept by :class:`~sim_bridge.robot.sim.TalosSim` at ``SimConfig.video.fps``
when ``record_frames`` is on), so a process that ran the simulation — the ROS
bridge included — can render at the end of the run, off the control loop::

    path = render_video(sim.model, sim.log.frames, out_dir / "run.mp4", sim.cfg.video)

Needs an offscreen OpenGL: ``MUJOCO_GL=osmesa`` (libosmesa6) is set here by
default if nothing was chosen, but it must be in the environment before
MuJoCo is first imported to take effect (the Makefile and the CLI do so).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import imageio.v2 as imageio
import mujoco

from reactive_stepping.errors import InvalidInputError, ModelError
from sim_bridge.robot.config import VideoConfig
from sim_bridge.robot.sim import Frame

LOG = logging.getLogger(__name__)

LOOKAT_HEIGHT = 0.9  # [m] the camera looks at the base position at this height


def render_video(
    model: mujoco.MjModel,
    frames: Sequence[Frame],
    path: Path,
    cfg: VideoConfig | None = None,
    base_qpos: slice = slice(0, 3),
) -> Path:
    """Render ``frames`` into an H.264 MP4 at ``cfg.fps``; returns ``path``."""
    cfg = cfg if cfg is not None else VideoConfig()
    if not frames:
        raise InvalidInputError("frames", 0, "nothing to render (record_frames was off?)")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=cfg.height, width=cfg.width)
    except Exception as exc:
        raise ModelError(
            f"offscreen rendering unavailable (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}"
        ) from exc
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance = cfg.distance
    camera.azimuth = cfg.azimuth_deg
    camera.elevation = cfg.elevation_deg
    options = mujoco.MjvOption()
    # group 1: robot visual meshes; group 2: floor and pendulum; not group 0 (collision hulls)
    options.geomgroup[:] = (0, 1, 1, 0, 0, 0)
    writer = imageio.get_writer(
        str(path), fps=cfg.fps, codec="libx264", quality=6, macro_block_size=8
    )
    try:
        for frame in frames:
            data.qpos[:] = frame.qpos
            data.mocap_pos[:] = frame.mocap_pos
            data.mocap_quat[:] = frame.mocap_quat
            mujoco.mj_kinematics(model, data)
            base = frame.qpos[base_qpos]
            camera.lookat[:] = (base[0], base[1], LOOKAT_HEIGHT)
            renderer.update_scene(data, camera=camera, scene_option=options)
            # software rendering: shadows and reflections would triple the cost
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            writer.append_data(renderer.render())
    finally:
        writer.close()
        renderer.close()
    LOG.info("wrote %s (%d frames at %.0f fps)", path, len(frames), cfg.fps)
    return path
