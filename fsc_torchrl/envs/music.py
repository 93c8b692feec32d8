"""Music player benchmark (paper section 5.5): spouts throw balls against keys to play a script.

``music_single`` (one spout, one ball) and ``music_double`` (two spouts, two balls, each ball its
own voice) run on the balance scene (the spout family, :mod:`fsc_torchrl.envs.spout_family`:
spout k reads ``action[:, 4k:4k + 4]``). The paper gives the reward, Omega and the seven keys;
there is no reference code. What we chose:

* **Keys.** A keyboard at the top: the box from ``key_plane`` (m, its lower face) to the
  domain's top over ``keyboard_x_range`` and the whole depth, a static collider that stops the
  balls and lets the fluid through (the jet is recycled above it). It is cut along x into seven
  equal keys ``C D E F G A B`` (:data:`fsc_torchrl.envs.music_scripts.KEY_NAMES`), each wider
  than a ball, so a ball under a key hits that key.
* **A hit** of ball j is the step its top (centre + the body's half height) comes within
  ``contact_tolerance`` of the key plane after a step where it did not (a rising edge: a ball held
  against the keys plays one note); the key is the one over the ball's centre.
* **The script** (``script``): ``"random"`` draws one per episode from the env's generator (the
  first note after ``first_note`` steps, then one every U[``note_interval``] steps, keys
  uniform); otherwise a shipped script's name or a file (:mod:`fsc_torchrl.envs.music_scripts`).
  Each ball's *target note* is the first of its notes not yet played or missed; a note is missed
  once ``hit_window`` steps have passed after its time.
* **Reward** (paper, per ball, summed)::

      r_j = I_hit (mu1 - mu2 |t - t*| - mu3 |k - k*|) - mu4 (1 - I_hit)      - w_b I_bound

  with ``hit_weights`` = (mu1, mu2 per step, mu3 per key, mu4 per step) against the target note
  (t*, k*); a hit consumes the note (it counts as played when k = k* and |t - t*| <=
  ``hit_window``). A hit after the last note scores nothing. A ball leaving ``bounds`` ends the
  episode with the penalty ``bound_penalty`` (our addition: without it, ending the episode early
  would save the per-step mu4).
* **Sub-goal Omega** (FEDG, per ball): the ball under the target key (|x - x_key| < half a key)
  within ``guide_window`` steps of its time. As the paper, the guide's reward is dense::

      r_Omega = sum_j [w1 exp(-k_p |p*_j - p_j|^2) + w2 exp(-k_v |v_j|^2)] + w3 I_Omega

  with ``guide_weights`` = (w1, w2, w3), p*_j the point ``guide_height`` below the target key
  (the keyboard's centre when no note is left) and I_Omega = every ball in its Omega. Since
  ``w3`` exceeds ``n (w1 + w2)``, ``|r_Omega| > n (w1 + w2)`` exactly inside Omega: the task's
  :attr:`MusicTask.subgoal_atol`, which FEDG uses unless ``fedg.subgoal_atol`` says otherwise.

Observation (blocks): ``body_positions`` (m), ``body_velocities`` (0.1 x m/s), ``notes`` (per
ball: the target key one-hot (7) and the time to its note in s, clipped to [-1, 2]; no note
left: zeros and 2), ``spout`` (8 per spout).

Metrics: ``keep_time``, ``bound_hit``, ``notes_played`` (hits of the right key within the
window, so far), ``hit_precision`` (played / notes due so far: notes consumed or past their
window; 0 before the first), ``timing_error`` (mean |t - t*| in steps over the played notes),
``hits`` (every hit, right or wrong), ``in_subgoal``.
"""

from dataclasses import dataclass

import numpy as np

from .ball_tasks import BALL_VELOCITY_SCALE, ObservationBlock, ObservationLayout
from .base import TaskOutput
from .music_scripts import KEY_NAMES, MusicScript, load_script, random_script
from .spout_family import SpoutFamilyConfig, SpoutTask, check_non_negative, check_range
from ..sim.scenes import BalanceScene
from ..sim.scenes.spec import body_points

#: the time-to-note observation is clipped to this range (s)
NOTE_TIME_CLIP = (-1.0, 2.0)
#: control steps a hit key stays lit in rendered frames
FLASH_STEPS = 25


@dataclass
class MusicConfig(SpoutFamilyConfig):
    """Music task parameters (SI units; y is up); the family's options in :class:`SpoutFamilyConfig`."""

    max_steps: int = 1500  #: episode length (control steps of 4 ms: 6 s)
    spawn: tuple = ((0.65, 0.6, 0.32), (1.05, 0.6, 0.32))  #: m, ball centres at reset
    spout_starts: tuple = ((0.65, 0.08, 0.32),)  #: m, one per spout (music_double: one per ball)
    bounds: tuple = ((0.4, 0.25, 0.12), (1.3, 0.9, 0.52))  #: m, box the ball centres must stay in
    spout_x_range: tuple = (0.4, 1.3)  #: m
    keyboard_x_range: tuple = (0.45, 1.25)  #: m, the seven keys side by side
    key_plane: float = 0.8  #: m, the keys' lower face
    contact_tolerance: float = 0.015  #: m, a ball top this close to the key plane touches the keys
    script: str = "random"  #: "random", a shipped script's name or a script file
    first_note: int = 150  #: random scripts: control steps before the first note's earliest time
    note_interval: tuple = (100, 150)  #: random scripts: control steps between a ball's notes
    hit_window: int = 50  #: control steps: a hit this close to its note plays it; later, it is missed
    hit_weights: tuple = (5.0, 0.05, 1.0, 0.005)  #: mu1, mu2 (per step), mu3 (per key), mu4 (per step)
    bound_penalty: float = 10.0  #: w_b, when a ball leaves bounds (the episode ends)
    guide_window: int = 60  #: control steps: Omega's |t - t*| < delta t
    guide_height: float = 0.55  #: m, p* of the guide reward: this height below the target key
    guide_weights: tuple = (0.25, 0.15, 1.0)  #: w1 position, w2 velocity, w3 inside Omega (per ball)

    def __post_init__(self):
        super().__post_init__()
        if len(self.spout_starts) != self.n_bodies:
            raise ValueError(f"the music tasks drive one spout per ball: {self.n_bodies} balls, "
                             f"{len(self.spout_starts)} spout_starts")
        check_range("keyboard_x_range", self.keyboard_x_range)
        check_range("note_interval", self.note_interval)
        for name in ("first_note", "hit_window", "guide_window"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be an integer >= 0 (control steps), got {v!r}")
        if np.asarray(self.hit_weights).shape != (4,) or not np.all(np.asarray(self.hit_weights) >= 0):
            raise ValueError(f"hit_weights must be 4 numbers >= 0 (mu1, mu2, mu3, mu4), got {self.hit_weights!r}")
        w = np.asarray(self.guide_weights, dtype=np.float64)
        if w.shape != (3,) or np.any(w < 0):
            raise ValueError(f"guide_weights must be 3 numbers >= 0 (w1, w2, w3), got {self.guide_weights!r}")
        if not w[2] > self.n_bodies * (w[0] + w[1]):
            raise ValueError(f"guide_weights: w3 = {w[2]} must exceed n_bodies (w1 + w2) = "
                             f"{self.n_bodies * (w[0] + w[1]):g}, so that r_Omega tells Omega apart")
        for name in ("contact_tolerance", "bound_penalty"):
            check_non_negative(name, getattr(self, name))
        if not self.bounds[0][1] < self.guide_height < self.key_plane < self.bounds[1][1] + 0.5:
            raise ValueError(f"need bounds' lower y < guide_height < key_plane: {self.bounds[0][1]}, "
                             f"{self.guide_height}, {self.key_plane}")


class MusicTask(SpoutTask):
    heuristic_name = "music"
    defines_subgoal = True
    metric_keys = ("keep_time", "bound_hit", "notes_played", "hit_precision", "timing_error", "hits", "in_subgoal")

    def __init__(self, config: MusicConfig = MusicConfig()):
        super().__init__(config)
        n, cfg = self.n_bodies, config
        lo, hi = cfg.keyboard_x_range
        self.key_width = (hi - lo) / len(KEY_NAMES)
        self.key_centers = lo + (np.arange(len(KEY_NAMES)) + 0.5) * self.key_width  #: [7] m
        pts, spacing = body_points(self.scene.shape, np.zeros(3), self.scene.n_ball, 3)
        self.half_height = float(pts[:, 1].max() + 0.5 * spacing)  #: m, centre to top of a body
        self.control_dt = self.scene.dt * self.scene.substeps
        self.fixed_script = None if cfg.script == "random" else load_script(cfg.script, n, self.control_dt,
                                                                            self.max_steps)
        self.observation_layout = ObservationLayout([
            ObservationBlock("body_positions", 3 * n), ObservationBlock("body_velocities", 3 * n),
            ObservationBlock("notes", (len(KEY_NAMES) + 1) * n), ObservationBlock("spout", 8 * self.n_spouts)])
        self._scripts = None  # [B] MusicScript of each env's episode
        self._next = None  # [B, n] index of each ball's target note
        self._contact = None  # [B, n] touching the keys at the last step
        self._counts = None  # [B, 4] notes played, notes due, hits, sum of played timing errors
        self._hit_log = None  # [B] lists of (step, ball, key, played) of the episode's hits

    def _scene_options(self) -> dict:
        cfg = self.config
        lo, hi = cfg.keyboard_x_range
        size = BalanceScene().size  # the domain (m): the keyboard reaches its top and both z walls
        return {"rigid_colliders": (((lo, cfg.key_plane, 0.0), (hi, size[1], size[2])),)}

    @property
    def subgoal_atol(self) -> float:
        """``|r_Omega| > subgoal_atol`` exactly inside Omega (see the module docstring)."""
        w1, w2, _ = self.config.guide_weights
        return self.n_bodies * (w1 + w2)

    # -- per-env state ------------------------------------------------------------------------
    def _allocate_episode_state(self, num_envs: int) -> None:
        super()._allocate_episode_state(num_envs)
        n = self.n_bodies
        empty = MusicScript(tuple(np.zeros(0, np.int64) for _ in range(n)), tuple(np.zeros(0, np.int64) for _ in range(n)))
        self._scripts = [self.fixed_script or empty] * num_envs
        self._next = np.zeros((num_envs, n), dtype=np.int64)
        self._contact = np.zeros((num_envs, n), dtype=bool)
        self._counts = np.zeros((num_envs, 4))
        self._hit_log = [[] for _ in range(num_envs)]

    def on_reset(self, solver, env_ids, rngs):
        super().on_reset(solver, env_ids, rngs)
        cfg = self.config
        for i, rng in zip(env_ids, rngs):
            self._scripts[i] = self.fixed_script or random_script(
                rng, self.n_bodies, self.max_steps, int(cfg.first_note), tuple(cfg.note_interval), int(cfg.hit_window) + 1)
        self._next[env_ids] = 0
        self._contact[env_ids] = False
        self._counts[env_ids] = 0.0
        for i in env_ids:
            self._hit_log[i] = []

    def scripts(self) -> list:
        """Each env's script of the current episode."""
        return list(self._scripts)

    def target_notes(self) -> tuple:
        """``(times [B, n], keys [B, n])`` of each ball's target note (time -1, key -1: none left)."""
        b, n = self._next.shape
        times, keys = np.full((b, n), -1, np.int64), np.full((b, n), -1, np.int64)
        for i in range(b):
            for j in range(n):
                k = self._next[i, j]
                if k < len(self._scripts[i].times[j]):
                    times[i, j], keys[i, j] = self._scripts[i].times[j][k], self._scripts[i].keys[j][k]
        return times, keys

    def hit_log(self, env: int = 0) -> list:
        """``(step, ball, key, played)`` of every hit of ``env``'s episode so far."""
        return list(self._hit_log[env])

    def key_under(self, x: np.ndarray) -> np.ndarray:
        """The key index over each x (m), clipped to the keyboard."""
        lo = self.config.keyboard_x_range[0]
        return np.clip(np.floor((x - lo) / self.key_width).astype(np.int64), 0, len(KEY_NAMES) - 1)

    # -- frames -------------------------------------------------------------------------------
    def decorate_frames(self, frames: np.ndarray, domain_size) -> np.ndarray:
        """The keys drawn on the keyboard: each ball's target key in its colour (brighter as the
        note nears), a key flashing green for a played note and red for a wrong hit (for
        ``FLASH_STEPS`` after it), dark lines between keys."""
        from ..sim.render import BODY_PALETTE

        frames = frames.copy()
        b, height, width = frames.shape[:3]
        sx, sy = width / domain_size[0], height / domain_size[1]
        col = lambda x: int(np.clip(round(x * sx), 0, width))
        top_row = 0
        bottom_row = int(np.clip(round(height - self.config.key_plane * sy), 0, height))
        lo = self.config.keyboard_x_range[0]
        edges = [col(lo + k * self.key_width) for k in range(len(KEY_NAMES) + 1)]
        times, keys = self.target_notes() if self._next is not None else (np.full((b, self.n_bodies), -1),) * 2
        steps = self._counted if self._counted is not None else np.zeros(b, np.int64)
        for i in range(b):
            for j in range(self.n_bodies):
                if keys[i, j] >= 0:
                    closeness = np.clip(1.0 - (times[i, j] - steps[i]) / 200.0, 0.25, 1.0)
                    color = 255 - closeness * (255 - np.asarray(BODY_PALETTE[j % len(BODY_PALETTE)]))
                    frames[i, top_row:bottom_row, edges[keys[i, j]]:edges[keys[i, j] + 1]] = color.astype(np.uint8)
            for t, j, key, played in self._hit_log[i] if self._hit_log is not None else ():
                if 0 <= steps[i] - t < FLASH_STEPS:
                    frames[i, top_row:bottom_row, edges[key]:edges[key + 1]] = (40, 180, 60) if played else (220, 40, 40)
            for e in edges:
                frames[i, top_row:bottom_row, max(e - 1, 0):e + 1] = (60, 60, 60)
        return frames

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(self, solver, steps) -> TaskOutput:
        cfg, b, n = self.config, solver.num_envs, self.n_bodies
        self._ensure_episode_state(b)
        p, v = self.read_bodies(solver)  # [B, n, 3]
        out = self.out_of_bounds(p)  # [B, n]
        steps = np.asarray(steps)
        contact = p[..., 1] + self.half_height >= cfg.key_plane - cfg.contact_tolerance
        mu1, mu2, mu3, mu4 = cfg.hit_weights
        reward = np.zeros(b)
        for i in np.flatnonzero(self.fresh_steps(steps)):
            t, script = steps[i], self._scripts[i]
            for j in range(n):
                times, keys = script.times[j], script.keys[j]
                while self._next[i, j] < len(times) and t > times[self._next[i, j]] + cfg.hit_window:
                    self._next[i, j] += 1  # missed
                    self._counts[i, 1] += 1
                hit = contact[i, j] and not self._contact[i, j]
                if not hit:
                    reward[i] -= mu4
                    continue
                key, played = int(self.key_under(p[i, j, 0])), False
                if self._next[i, j] < len(times):
                    dt, dk = abs(t - times[self._next[i, j]]), abs(key - keys[self._next[i, j]])
                    reward[i] += mu1 - mu2 * dt - mu3 * dk
                    played = dk == 0 and dt <= cfg.hit_window
                    self._counts[i] += (played, 1, 1, dt if played else 0.0)
                    self._next[i, j] += 1
                else:
                    self._counts[i, 2] += 1
                self._hit_log[i].append((int(t), j, key, bool(played)))
            self._contact[i] = contact[i]
        hit_bound = out.any(axis=1)
        reward = reward - cfg.bound_penalty * hit_bound
        note_t, note_k = self.target_notes()
        has_note = note_k >= 0
        onehot = np.zeros((b, n, len(KEY_NAMES)))
        onehot[has_note] = np.eye(len(KEY_NAMES))[note_k[has_note]]
        to_note = np.where(has_note, (note_t - steps[:, None]) * self.control_dt, NOTE_TIME_CLIP[1])
        notes = np.concatenate([onehot, np.clip(to_note, *NOTE_TIME_CLIP)[..., None]], axis=2)
        # the guide: every ball under its target key within guide_window of its time
        key_x = np.where(has_note, self.key_centers[np.maximum(note_k, 0)], np.mean(cfg.keyboard_x_range))
        under = np.abs(p[..., 0] - key_x) < 0.5 * self.key_width
        near = has_note & (np.abs(note_t - steps[:, None]) < cfg.guide_window)
        in_subgoal = np.all(under & near, axis=1)
        depth = np.broadcast_to([c[2] for c in cfg.spawn[:n]], key_x.shape)  # each ball's own spawn z
        goal = np.stack([key_x, np.full_like(key_x, cfg.guide_height), depth], axis=2)
        w1, w2, w3 = cfg.guide_weights
        guide = (w1 * np.exp(-cfg.position_sharpness * np.sum((goal - p) ** 2, axis=2))
                 + w2 * np.exp(-cfg.velocity_sharpness * np.sum(v**2, axis=2))).sum(axis=1) + w3 * in_subgoal
        played, due, hits, timing = self._counts.T
        parts = {"body_positions": p.reshape(b, -1), "body_velocities": BALL_VELOCITY_SCALE * v.reshape(b, -1),
                 "notes": notes.reshape(b, -1), "spout": self.spout_observation()}
        metrics = {"keep_time": steps, "bound_hit": hit_bound, "notes_played": played,
                   "hit_precision": played / np.maximum(due, 1), "timing_error": timing / np.maximum(played, 1),
                   "hits": hits, "in_subgoal": in_subgoal}
        return TaskOutput(observation=self.observation_layout.assemble(parts), reward=reward, terminated=hit_bound,
                          metrics=metrics, subgoal_reward=guide)


__all__ = ["MusicConfig", "MusicTask", "NOTE_TIME_CLIP"]
