"""Music scripts of the music tasks: which key each ball must hit, and when.

A script is a text file, one note per line::

    # comments and blank lines are ignored
    # <time (s from the episode's start)> <key> [<ball>]
    0.8  C
    1.3  E
    1.3  G  1

Keys are the seven notes ``C D E F G A B`` left to right (or their indices 0-6); the ball
(voice) is 0 unless given (``music_double`` plays two: 0 and 1). Each ball's notes must come in
time order and within the episode. Malformed lines raise a ValueError naming the line.

The package ships a few (:data:`SHIPPED_SCRIPTS`, files in ``scripts/``); ``random_script``
draws a new one per episode from the env's generator.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Tuple

import numpy as np

#: the seven keys, left (smallest x) to right
KEY_NAMES = ("C", "D", "E", "F", "G", "A", "B")
SCRIPT_DIR = Path(__file__).with_name("scripts")
#: name -> file of the scripts that ship with the package
SHIPPED_SCRIPTS = {p.stem: p for p in sorted(SCRIPT_DIR.glob("*.txt"))}


@dataclass(frozen=True)
class MusicScript:
    """Notes per ball: ``times[j]`` (control steps, increasing) and ``keys[j]`` (0-6) of ball j."""

    times: Tuple[np.ndarray, ...]
    keys: Tuple[np.ndarray, ...]

    @property
    def n_balls(self) -> int:
        return len(self.times)

    def __len__(self) -> int:
        return sum(len(t) for t in self.times)


def parse_key(token: str) -> int:
    if token.upper() in KEY_NAMES:
        return KEY_NAMES.index(token.upper())
    if token.isdigit() and int(token) < len(KEY_NAMES):
        return int(token)
    raise ValueError(f"unknown key {token!r}; valid: {' '.join(KEY_NAMES)} or 0-{len(KEY_NAMES) - 1}")


def parse_script(text: str, n_balls: int, control_dt: float, max_steps: int, source: str = "<script>") -> MusicScript:
    """The :class:`MusicScript` of ``text`` for ``n_balls`` balls; times (s) become control steps of
    ``control_dt`` (s), rounded. ValueError naming ``source`` and the line for a malformed one."""
    times = [[] for _ in range(n_balls)]
    keys = [[] for _ in range(n_balls)]
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source}, line {number} ({raw.strip()!r})"
        fields = line.split()
        if len(fields) not in (2, 3):
            raise ValueError(f"{where}: a note is '<time s> <key> [<ball>]'")
        try:
            t = float(fields[0])
        except ValueError:
            raise ValueError(f"{where}: time {fields[0]!r} is not a number of seconds") from None
        try:
            key = parse_key(fields[1])
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        ball = fields[2] if len(fields) == 3 else "0"
        if not (ball.isdigit() and int(ball) < n_balls):
            raise ValueError(f"{where}: ball {ball!r} is not one of this task's balls 0..{n_balls - 1}")
        ball = int(ball)
        step = int(round(t / control_dt))
        if not (np.isfinite(t) and 0 < step <= max_steps):
            raise ValueError(f"{where}: time {t} s is outside the episode (0, {max_steps * control_dt:g}] s")
        if times[ball] and step <= times[ball][-1]:
            raise ValueError(f"{where}: time {t} s is not after ball {ball}'s previous note "
                             f"({times[ball][-1] * control_dt:g} s): notes must come in time order")
        times[ball].append(step)
        keys[ball].append(key)
    if not any(times):
        raise ValueError(f"{source}: the script has no notes")
    return MusicScript(tuple(np.asarray(t, dtype=np.int64) for t in times),
                       tuple(np.asarray(k, dtype=np.int64) for k in keys))


def load_script(name_or_path: str, n_balls: int, control_dt: float, max_steps: int) -> MusicScript:
    """A shipped script by name (:data:`SHIPPED_SCRIPTS`) or a script file by path."""
    path = SHIPPED_SCRIPTS.get(name_or_path, Path(name_or_path))
    if not path.is_file():
        raise ValueError(f"no music script {name_or_path!r}: not a shipped one ({sorted(SHIPPED_SCRIPTS)}, or "
                         f"'random') and no such file")
    return parse_script(path.read_text(), n_balls, control_dt, max_steps, source=str(path))


def random_script(rng: np.random.Generator, n_balls: int, max_steps: int, first_note: int, interval: tuple,
                  tail: int) -> MusicScript:
    """Random notes for every ball: the first after ``first_note`` + U[0, interval[1]) steps, then
    every U[interval] steps (integers), keys uniform, none later than ``max_steps - tail``."""
    lo, hi = (int(x) for x in interval)
    times, keys = [], []
    for _ in range(n_balls):
        t = first_note + int(rng.integers(0, hi))
        ts = []
        while t <= max_steps - tail:
            ts.append(t)
            t += int(rng.integers(lo, hi + 1))
        times.append(np.asarray(ts, dtype=np.int64))
        keys.append(rng.integers(0, len(KEY_NAMES), size=len(ts)).astype(np.int64))
    return MusicScript(tuple(times), tuple(keys))


__all__ = ["KEY_NAMES", "MusicScript", "SHIPPED_SCRIPTS", "load_script", "parse_key", "parse_script",
           "random_script"]
