"""A 3-D view of the vehicle for env.render() and `quadftc animate`: arms, rotors shaded by
speed (the lost rotor marked), the thrust vector, the trail and the reference, with time
and mode in the caption. Matplotlib (Agg) only: works on a headless machine; GIF through
Pillow (a matplotlib dependency), MP4 where an ffmpeg writer is installed."""

from __future__ import annotations

from typing import Any

import numpy as np

from .plant.vehicle import N_ROTORS, Vehicle

SIZE_IN, DPI = 4.0, 100  # 400 x 400 pixels
VIEW_M = 1.5  # half-width of the box around the vehicle [m]
ARM_SCALE = 4.0  # arms drawn this many times their length (visible at the path's scale)


class Renderer:
    def __init__(self, v: Vehicle, reference: np.ndarray | None = None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.v = v
        self.fig = Figure(figsize=(SIZE_IN, SIZE_IN), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_subplot(projection="3d")
        self.ax = ax
        self.arm = np.array([r.position_m for r in v.rotors]) * ARM_SCALE
        self.arm_len = float(np.max(np.linalg.norm(self.arm, axis=1)))
        if reference is not None and len(reference):
            ax.plot(reference[:, 0], reference[:, 1], reference[:, 2], color="0.6", lw=0.8,
                    ls="--", label="reference")
        (self.trail,) = ax.plot([], [], [], color="tab:blue", lw=1.0, label="trail")
        self.arms = [ax.plot([], [], [], color="k", lw=2.0)[0] for _ in range(N_ROTORS)]
        self.rotors = ax.scatter(np.zeros(N_ROTORS), np.zeros(N_ROTORS), np.zeros(N_ROTORS),
                                 s=60, c=np.zeros(N_ROTORS), cmap="viridis", vmin=0.0, vmax=1.0,
                                 depthshade=False)
        (self.lost,) = ax.plot([], [], [], "rx", ms=12, mew=3, label="lost rotor")
        (self.thrust,) = ax.plot([], [], [], color="tab:red", lw=2.0, label="thrust")
        self.caption = self.fig.text(0.02, 0.97, "", va="top", fontsize=9, family="monospace")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        from matplotlib.ticker import MaxNLocator

        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(3))
        ax.grid(False)
        ax.legend(loc="lower left", fontsize=7)

    def draw(self, pos: np.ndarray, R: np.ndarray, omega: np.ndarray, eff: np.ndarray, t: float,
             mode: str, trail: np.ndarray | None) -> np.ndarray:
        """The frame (H, W, 3) uint8 at position pos [m], attitude R (body to earth), rotor
        speeds omega [rad/s] and effectiveness eff."""
        ends = pos + np.column_stack([self.arm, np.zeros(N_ROTORS)]) @ R.T
        for line, e in zip(self.arms, ends, strict=True):
            line.set_data_3d([pos[0], e[0]], [pos[1], e[1]], [pos[2], e[2]])
        self.rotors._offsets3d = (ends[:, 0], ends[:, 1], ends[:, 2])
        self.rotors.set_array(np.clip(np.abs(omega) / self.v.speed_max_rad_s, 0.0, 1.0))
        dead = np.asarray(eff) <= 0.0
        self.lost.set_data_3d(ends[dead, 0], ends[dead, 1], ends[dead, 2])
        tip = pos + R[:, 2] * self.arm_len
        self.thrust.set_data_3d([pos[0], tip[0]], [pos[1], tip[1]], [pos[2], tip[2]])
        if trail is not None and len(trail):
            self.trail.set_data_3d(trail[:, 0], trail[:, 1], trail[:, 2])
        ax = self.ax
        ax.set_xlim(pos[0] - VIEW_M, pos[0] + VIEW_M)
        ax.set_ylim(pos[1] - VIEW_M, pos[1] + VIEW_M)
        ax.set_zlim(max(0.0, pos[2] - VIEW_M), max(0.0, pos[2] - VIEW_M) + 2 * VIEW_M)
        self.caption.set_text(f"t = {t:6.2f} s   {self.v.name}\nmode: {mode}")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def rotation_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-earth rotation of ZYX Euler angles [rad] (Eq. 12, plant.model)."""
    from .plant.model import euler_matrices

    R, W = np.zeros((3, 3)), np.zeros((3, 3))
    euler_matrices(phi, theta, psi, R, W)
    return R

FPS = 25.0
MAX_FRAMES = 100_000


def animate_run(run_dir, out_file, fps: float = FPS, progress=None) -> int:
    """Render the flight in run_dir (timeseries.csv, scenario.json of `quadftc run`) to
    out_file (.gif; .mp4 where ffmpeg is available); returns frames written."""
    import json
    from pathlib import Path

    from ._schema import InputError, validate
    from .metrics import _mode_name
    from .plant.vehicle import Vehicle

    run_dir, out_file = Path(run_dir), Path(out_file)
    series, scn_file = run_dir / "timeseries.csv", run_dir / "scenario.json"
    for f in (series, scn_file):
        if not f.is_file():
            raise InputError(f"{str(run_dir)!r} is not a run folder ({f.name} is missing)")
    suffix = out_file.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise InputError(f"--out {str(out_file)!r}: the file must end in .gif or .mp4")
    if suffix == ".mp4" and not _ffmpeg():
        raise InputError("writing .mp4 needs ffmpeg (pip install 'quadftc[anim]' or an "
                         "ffmpeg on PATH); .gif needs nothing more")
    try:
        scn = json.loads(scn_file.read_text())
        v = validate(Vehicle, scn["plant"])
        data = np.genfromtxt(series, delimiter=",", names=True)
    except (ValueError, KeyError, TypeError, InputError) as e:
        raise InputError(f"{str(run_dir)!r}: cannot read the run ({type(e).__name__})") from None
    if data.ndim == 0 or len(data) < 2:
        raise InputError(f"{str(run_dir)!r}: the time series has fewer than 2 rows")
    t = data["t_s"]
    frames = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    if len(frames) > MAX_FRAMES:
        raise InputError(f"{len(frames)} frames (at most {MAX_FRAMES}): lower the frame rate")
    idx = np.clip(np.searchsorted(t, frames), 0, len(t) - 1)
    pos = np.column_stack([data["x_m"], data["y_m"], data["z_m"]])
    ref = np.column_stack([data["x_ref_m"], data["y_ref_m"], data["z_ref_m"]])
    omega = np.column_stack([data[f"omega{k}_rad_s"] for k in range(1, N_ROTORS + 1)])
    eff = np.column_stack([data[f"eff{k}"] for k in range(1, N_ROTORS + 1)])
    r = Renderer(v, ref)
    out_file.parent.mkdir(parents=True, exist_ok=True)  # every input checked by now
    sink = _GifSink(out_file, fps) if suffix == ".gif" else _Mp4Sink(out_file, fps)
    try:
        for n, i in enumerate(idx):
            R = rotation_from_euler(data["phi_rad"][i], data["theta_rad"][i], data["psi_rad"][i])
            mode = _mode_name(int(data["mode"][i])) or "nominal"
            sink.add(r.draw(pos[i], R, omega[i], eff[i], float(t[i]), mode, pos[: i + 1]))
            if progress is not None and n % 25 == 0:
                progress(min(25, len(idx) - n))
        sink.close()
    except BaseException:
        sink.abort()
        raise
    return len(idx)


class _GifSink:
    """Frames quantised to 128 colours, written as one GIF at the end (Pillow)."""

    def __init__(self, file, fps: float) -> None:
        self.file, self.fps = file, fps
        self.frames: list = []

    def add(self, rgb: np.ndarray) -> None:
        from PIL import Image

        self.frames.append(Image.fromarray(rgb).quantize(colors=128,
                                                          method=Image.Quantize.FASTOCTREE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(self.file, save_all=True, append_images=rest, loop=0,
                   duration=int(round(1000.0 / self.fps)))

    def abort(self) -> None:
        self.frames = []


class _Mp4Sink:
    """Frames piped to ffmpeg (imageio-ffmpeg, the `anim` extra), H.264."""

    def __init__(self, file, fps: float) -> None:
        import imageio_ffmpeg

        self.file, self.fps = file, fps
        self.gen: Any = None
        self._ff = imageio_ffmpeg

    def add(self, rgb: np.ndarray) -> None:
        if self.gen is None:
            h, w = rgb.shape[:2]
            self.gen = self._ff.write_frames(str(self.file), (w, h), fps=self.fps,
                                             macro_block_size=1, quality=7)
            self.gen.send(None)
        self.gen.send(np.ascontiguousarray(rgb))

    def close(self) -> None:
        if self.gen is not None:
            self.gen.close()

    def abort(self) -> None:
        self.close()


def _ffmpeg() -> bool:
    try:
        import imageio_ffmpeg

        return bool(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        return False
