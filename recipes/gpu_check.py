"""One check of a GPU machine (issue 17): do the GPU kernels agree with the CPU ones, how fast
are they, and does training run on the GPU; everything in one JSON.

    python recipes/gpu_check.py                       # on a CUDA machine, under 10 minutes
    python recipes/gpu_check.py arch=cpu threads=1 fast_compile=true agreement.steps=3 \\
        benchmark.scenes.paper2d=[1,2] benchmark.scenes.paper3d=[1,2] benchmark.steps=3 \\
        benchmark.max_warmup_steps=3 train.total_frames=400 train.frames_per_batch=200 \\
        train.init_random_frames=200                 # a CPU dry run (tests/test_gpu_check.py runs a smaller one)

Writes ``<out_dir>/gpu_check.json`` (default ``outputs/gpu_check/<time>/``) and, next to it,
``logs/`` (each subprocess's output), ``agreement/`` (the final states, ``.npz``),
``benchmark/`` (one recipes/benchmark.py JSON per run) and ``train/run/`` (the training run).
Phases (``phases``, in this order):

1. ``agreement``: the same small scenes (``agreement.scenes``: scoop with shared and two-phase
   coupling, squeeze, the 3D balance scene at small quality), the same seeded initial states and
   commands, run for ``agreement.steps`` control steps once with ``schedule=particle_parallel`` on
   ``arch`` and once with ``schedule=env_parallel`` on the CPU, each side in its own process
   (Taichi's arch is chosen once per process), which saves its states after the first and the
   last step; the max abs differences of particle positions, body positions (``atol``) and the
   kinematic spoon and walls (``driver_atol``), as tests/test_solver.py's schedule agreement test.
   ``agreement.repeat`` runs the particle_parallel side twice: GPU float atomics add in a
   varying order, so its run-to-run difference tells roundoff growth from a real disagreement.
2. ``benchmark``: ``recipes/benchmark.py scene=<s> num_envs=<n> arch=<arch>`` for every scene and
   env count of ``benchmark.scenes`` (default paper2d at 1, 64, 256 envs, paper3d at 1, 16).
3. ``train``: ``recipes/train.py experiment=<train.experiment> arch=<arch> device=<device>`` for
   ``train.total_frames`` frames; its summary.json's figures.

The JSON: ``ok``, ``exit_code``, ``config``, ``environment`` (Python, taichi and torch versions,
``torch.cuda`` device, nvidia-smi, git commit), ``preflight``, ``phases.<name>`` (each with
``ok``, ``wall_s``, ``error`` when it failed) and ``wall_s``. Before anything long starts, a
preflight checks that ``arch=cuda``/``gpu`` gets a GPU from Taichi (which otherwise falls back to
the CPU silently) and that torch sees CUDA when the training device is ``cuda``: without them the
script writes the JSON with the error and exits with status 2. A phase that fails is recorded
with its error and the script goes on; the exit status is then 1 (0 when everything passed).

Options (conf/gpu_check.yaml, every size and count with a default): ``arch`` (cuda), ``device``
(null: cuda on a GPU arch), ``threads``, ``torch_threads``, ``fast_compile``, ``out_dir``,
``phases``, ``budget_s`` (no subprocess starts after it; default 540 s), ``timeout_s`` (per
subprocess), ``agreement.{num_envs, steps, seed, command_seed, wall_accel, atol, driver_atol,
repeat, parallel, scenes}``, ``benchmark.{scenes, steps, warmup_steps, max_warmup_steps}``,
``train.{experiment, total_frames, frames_per_batch, init_random_frames, num_envs,
eval_episodes, eval_num_envs, collector_mode, overrides}``.
"""

import json
import os
import platform
import shutil
import subprocess
import sys
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
JSON_NAME = "gpu_check.json"
GPU_ARCHS = ("cuda", "gpu")
#: the summary.json keys the train phase reports
TRAIN_KEYS = ("frames", "updates", "frames_per_s", "updates_per_s", "env_steps_per_s", "final_eval_return",
              "final_eval_return_std", "eval_episodes", "wall_clock_s", "sim_s", "learn_s", "collector_mode")
#: the benchmark keys of the phase's summary table
BENCH_KEYS = ("scene", "num_envs", "arch", "schedule", "ms_per_step", "ms_per_env_step", "env_steps_per_s",
              "compile_s", "unstable_envs")
#: agreement: compared arrays -> tolerance option (None: reported, not checked)
CHECKED = {"p_x": "atol", "body_position": "atol", "driver_center": "driver_atol", "wall_position": "driver_atol",
           "p_v": None, "body_velocity": None}
SNAPSHOTS = ("first", "final")


class PreflightError(RuntimeError):
    pass


# ------------------------------------------------------------------------------------------------
# subprocess side: the agreement runs and the Taichi probe (no Hydra)
# ------------------------------------------------------------------------------------------------

def make_spec(spec: str, quality: float):
    from fsc_torchrl.sim.scenes import BalanceScene, ScoopScene, SqueezeScene

    specs = {"scoop": ScoopScene, "squeeze": SqueezeScene, "balance": BalanceScene}
    if spec not in specs:
        raise ValueError(f"unknown agreement scene spec {spec!r}; valid: {sorted(specs)}")
    return specs[spec](quality=float(quality))


def snapshot(solver) -> dict:
    import numpy as np

    p = solver.particles(env=None)
    out = {"p_x": p["x"], "p_v": p["v"], "p_active": p["active"], "unstable": solver.unstable}
    if solver.bodies.n:
        body = solver.body_state()
        out.update(body_position=body["position"], body_velocity=body["velocity"])
    if solver.drivers.n:
        out["driver_center"] = solver.driver_state()["center"]
    if solver.walls.n:
        out["wall_position"] = solver.wall_state()["position"]
    return {k: np.asarray(v) for k, v in out.items()}


def agreement_worker(job_file: str) -> None:
    """Run every scene of the job (``--agreement-worker job.json``) and save its snapshots."""
    job = json.loads(Path(job_file).read_text())
    import numpy as np

    from fsc_torchrl.sim.runtime import init_taichi

    runtime = init_taichi(job["arch"], threads=job["threads"], fast_compile=job["fast_compile"])
    import taichi as ti

    from fsc_torchrl.sim import MPMSolver

    meta = {"arch": job["arch"], "schedule": job["schedule"], "runtime_arch": runtime.arch,
            "taichi_arch": str(ti.lang.impl.current_cfg().arch).split(".")[-1], "threads": runtime.threads,
            "scenes": {}}
    arrays = {}
    n, steps, seed = int(job["num_envs"]), int(job["steps"]), int(job["seed"])
    for name, scene in job["scenes"].items():
        start = time.perf_counter()
        spec = make_spec(scene["spec"], scene["quality"])
        layout, state0 = spec.build(np.random.default_rng(seed))
        states = [state0] + [spec.build(np.random.default_rng(seed + k))[1] for k in range(1, n)]
        solver = MPMSolver(layout, spec.solver_config(job["schedule"], rigid_coupling=scene["coupling"]), num_envs=n)
        solver.reset(states)
        rng = np.random.default_rng(int(job["command_seed"]))
        if solver.spouts.n:
            solver.set_spout_commands(*spec.spout_commands(n))
        step_s = []
        for t in range(steps):
            if solver.drivers.n:
                solver.set_driver_commands(*spec.driver_commands(rng.uniform(-1, 1, (n, 3))))
            if solver.walls.n:
                accel = float(job["wall_accel"])
                solver.set_wall_commands(rng.uniform(-accel, accel, (n, solver.walls.n)).astype(np.float32))
            t0 = time.perf_counter()
            solver.step()
            ti.sync()
            step_s.append(time.perf_counter() - t0)
            if t == 0 or t == steps - 1:
                for key, value in snapshot(solver).items():
                    if t == 0:
                        arrays[f"{name}/first/{key}"] = value
                    if t == steps - 1:
                        arrays[f"{name}/final/{key}"] = value
        desc = solver.describe()
        meta["scenes"][name] = {"schedule": desc["schedule"], "rigid_coupling": desc["rigid_coupling"],
                                "grid": desc["grid"], "substeps": desc["substeps"], "capacity": desc["capacity"],
                                "steps": steps, "first_step_s": round(step_s[0], 3) if step_s else None,
                                "later_steps_s": round(sum(step_s[1:]), 3), "wall_s": round(time.perf_counter() - start, 3)}
        print(f"{name}: {meta['scenes'][name]}", flush=True)
    np.savez(job["out_npz"], **arrays)
    Path(job["out_meta"]).write_text(json.dumps(meta, indent=2) + "\n")


def probe_taichi(arch: str) -> None:
    """``--probe-taichi <arch>``: print one JSON line with the backend Taichi gives ``arch``."""
    import taichi as ti

    result = {"taichi_version": ".".join(str(v) for v in ti.__version__)}
    try:
        from fsc_torchrl.sim.runtime import init_taichi

        runtime = init_taichi(arch, threads=1 if arch == "cpu" else None)
        result.update(runtime_arch=runtime.arch, taichi_arch=str(ti.lang.impl.current_cfg().arch).split(".")[-1])
    except Exception as err:  # noqa: BLE001 - reported to the parent
        result["error"] = f"{type(err).__name__}: {err}"
    print("PROBE " + json.dumps(result), flush=True)


# ------------------------------------------------------------------------------------------------
# the parent: preflight, phases, the JSON
# ------------------------------------------------------------------------------------------------

class Check:
    def __init__(self, cfg):
        from omegaconf import OmegaConf

        self.cfg = cfg
        self.conf = OmegaConf.to_container(cfg, resolve=True)
        self.out = Path(str(cfg.out_dir)).absolute()
        self.logs = self.out / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.start = time.perf_counter()
        self.arch = str(cfg.arch)
        self.device = str(cfg.device) if cfg.device is not None else ("cuda" if self.arch in GPU_ARCHS else "cpu")
        self.report = {"ok": False, "exit_code": None, "config": self.conf, "device": self.device,
                       "out_dir": str(self.out), "environment": {}, "preflight": {}, "phases": {}}
        self.child_env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}

    # -- helpers ---------------------------------------------------------------------------------
    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def write(self) -> Path:
        self.report["wall_s"] = round(self.elapsed(), 2)
        path = self.out / JSON_NAME
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.report, indent=2, default=str) + "\n")
        tmp.replace(path)
        return path

    def cpu_threads(self) -> list:
        return [] if self.cfg.threads is None else [f"threads={int(self.cfg.threads)}"]

    def launch(self, name: str, args: list):
        """Start ``python <args>`` with its output in logs/<name>.log, or return the reason why not."""
        left = float(self.cfg.budget_s) - self.elapsed()
        if left <= 0:
            return None, f"skipped: the budget of budget_s={self.cfg.budget_s} s was spent"
        log = open(self.logs / f"{name}.log", "w")
        cmd = [sys.executable] + [str(a) for a in args]
        log.write("$ " + " ".join(cmd) + "\n")
        log.flush()
        proc = subprocess.Popen(cmd, cwd=os.getcwd(), env=self.child_env, stdout=log, stderr=subprocess.STDOUT)
        return {"name": name, "proc": proc, "log": log, "t0": time.perf_counter(),
                "limit": min(float(self.cfg.timeout_s), left), "cmd": cmd}, None

    def finish(self, job) -> dict:
        """Wait for a launched job; its return code, wall time and (failed) its log's tail."""
        proc = job["proc"]
        remaining = job["limit"] - (time.perf_counter() - job["t0"])
        timed_out = False
        try:
            proc.wait(timeout=max(remaining, 0.1))
        except subprocess.TimeoutExpired:
            timed_out = True
            proc.kill()
            proc.wait()
        job["log"].close()
        out = {"returncode": proc.returncode, "wall_s": round(time.perf_counter() - job["t0"], 2),
               "log": str(self.logs / f"{job['name']}.log"), "command": " ".join(job["cmd"])}
        if timed_out:
            out["error"] = f"timed out after {job['limit']:.0f} s (timeout_s={self.cfg.timeout_s}, budget_s={self.cfg.budget_s})"
        elif proc.returncode != 0:
            out["error"] = f"exit status {proc.returncode}: " + self.tail(job["name"])
        return out

    def run(self, name: str, args: list) -> dict:
        job, why = self.launch(name, args)
        return {"error": why} if job is None else self.finish(job)

    def tail(self, name: str, chars: int = 2000) -> str:
        text = (self.logs / f"{name}.log").read_text(errors="replace")
        return text[-chars:]

    # -- environment and preflight ---------------------------------------------------------------
    def environment(self) -> dict:
        env = {"python": sys.version.split()[0], "platform": platform.platform(), "cpu_count": os.cpu_count(),
               "hostname": platform.node()}
        try:
            import torch

            env.update(torch_version=torch.__version__, torch_cuda_version=torch.version.cuda,
                       torch_cuda_available=torch.cuda.is_available())
            if torch.cuda.is_available():
                env.update(torch_cuda_device=torch.cuda.get_device_name(0), torch_cuda_device_count=torch.cuda.device_count(),
                           torch_cuda_memory_gib=round(torch.cuda.get_device_properties(0).total_memory / 2**30, 2))
        except Exception as err:  # noqa: BLE001
            env["torch_error"] = f"{type(err).__name__}: {err}"
        if shutil.which("nvidia-smi"):
            try:
                env["nvidia_smi"] = subprocess.run(
                    ["nvidia-smi", "--query-gpu=name,driver_version,memory.total", "--format=csv,noheader"],
                    capture_output=True, text=True, timeout=30).stdout.strip()
            except Exception as err:  # noqa: BLE001
                env["nvidia_smi"] = f"failed: {err}"
        try:
            env["git_commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True,
                                               timeout=10).stdout.strip() or None
        except Exception:  # noqa: BLE001
            env["git_commit"] = None
        return env

    def preflight(self) -> None:
        """Fail fast (PreflightError) if the GPU the options ask for is not there."""
        errors = []
        env = self.report["environment"]
        if self.device.startswith("cuda") and "train" in self.cfg.phases and not env.get("torch_cuda_available"):
            built = (f"built for CUDA {env['torch_cuda_version']}" if env.get("torch_cuda_version")
                     else "a build without CUDA")
            errors.append(f"no CUDA device for torch: torch.cuda.is_available() is False (torch "
                          f"{env.get('torch_version')}, {built}); the train "
                          f"phase needs device={self.device} (install a CUDA build of torch, or run device=cpu)")
        probe = subprocess.run([sys.executable, __file__, "--probe-taichi", self.arch], cwd=os.getcwd(),
                               env=self.child_env, capture_output=True, text=True, timeout=300)
        lines = [line for line in probe.stdout.splitlines() if line.startswith("PROBE ")]
        result = json.loads(lines[-1][6:]) if lines else {"error": f"probe exited {probe.returncode}: {probe.stderr[-1500:]}"}
        env.update({k: v for k, v in result.items() if k != "error"})
        if "error" in result:
            errors.append(f"no GPU backend for Taichi with arch={self.arch}: {result['error']}"
                          if self.arch in GPU_ARCHS else f"Taichi failed on arch={self.arch}: {result['error']}")
        elif self.arch in GPU_ARCHS and result.get("runtime_arch") == "cpu":
            errors.append(f"no GPU backend for Taichi with arch={self.arch}: Taichi fell back to "
                          f"{result.get('taichi_arch')} (the CPU)")
        self.report["preflight"] = {"ok": not errors, "errors": errors}
        if errors:
            raise PreflightError("; ".join(errors))

    # -- phase 1: agreement ----------------------------------------------------------------------
    def phase_agreement(self) -> dict:
        import numpy as np

        a = self.conf["agreement"]
        folder = self.out / "agreement"
        folder.mkdir(parents=True, exist_ok=True)
        sides = {"particle_parallel": (self.arch, "particle_parallel"), "env_parallel": ("cpu", "env_parallel")}
        if a["repeat"]:
            sides["particle_parallel_repeat"] = (self.arch, "particle_parallel")
        jobs, results = {}, {}
        for side, (arch, schedule) in sides.items():
            job = {"arch": arch, "schedule": schedule, "fast_compile": bool(self.cfg.fast_compile),
                   "threads": None if arch in GPU_ARCHS else self.cfg.threads,
                   "scenes": a["scenes"], "out_npz": str(folder / f"{side}.npz"), "out_meta": str(folder / f"{side}.json"),
                   **{k: a[k] for k in ("num_envs", "steps", "seed", "command_seed", "wall_accel")}}
            if int(job["steps"]) < 1:
                raise ValueError(f"agreement.steps must be >= 1, got {job['steps']}")
            (folder / f"{side}_job.json").write_text(json.dumps(job, indent=2))
            args = [__file__, "--agreement-worker", folder / f"{side}_job.json"]
            if a["parallel"]:
                launched, why = self.launch(f"agreement_{side}", args)
                jobs[side] = launched
                if launched is None:
                    results[side] = {"error": why}
            else:
                results[side] = self.run(f"agreement_{side}", args)
        for side, job in jobs.items():
            if job is not None:
                results[side] = self.finish(job)
        for side, res in results.items():
            if "error" not in res:
                res.update(json.loads((folder / f"{side}.json").read_text()))
                arch = sides[side][0]
                if arch in GPU_ARCHS and res["runtime_arch"] == "cpu":
                    res["error"] = f"ran on {res['taichi_arch']}, not on a GPU"
        out = {"sides": results, "tolerance": {"atol": a["atol"], "driver_atol": a["driver_atol"]},
               "checked": {k: v for k, v in CHECKED.items() if v}, "scenes": {}}
        failed = [f"{side}: {res['error']}" for side, res in results.items() if "error" in res]
        if any("error" in results[side] for side in ("particle_parallel", "env_parallel")):
            out["ok"], out["error"] = False, "; ".join(failed)
            return out
        data = {side: np.load(self.out / "agreement" / f"{side}.npz") for side in results if "error" not in results[side]}
        for name in a["scenes"]:
            scene = {"pass": True, "reasons": []}
            for snap in SNAPSHOTS:
                scene[snap] = diff = compare(data["particle_parallel"], data["env_parallel"], f"{name}/{snap}")
                if snap == "final":
                    for key, tol in CHECKED.items():
                        value = diff["max_abs"].get(key, 0.0)
                        if tol and value is None:
                            scene["reasons"].append(f"{key} is non-finite")
                        elif tol and not value <= a[tol]:
                            scene["reasons"].append(f"{key} differs by {value:.3g} > {tol}={a[tol]}")
                    if diff["active_mismatch"]:
                        scene["reasons"].append(f"{diff['active_mismatch']} particles active on one side only")
                    if diff["unstable"]:
                        scene["reasons"].append(f"unstable envs: {diff['unstable']}")
            if "particle_parallel_repeat" in data:
                scene["repeat_final"] = compare(data["particle_parallel"], data["particle_parallel_repeat"],
                                                f"{name}/final")
            scene["pass"] = not scene["reasons"]
            out["scenes"][name] = scene
        bad = [n for n, s in out["scenes"].items() if not s["pass"]]
        out["ok"] = not bad and not failed
        if bad or failed:
            out["error"] = "; ".join(failed + [f"{n}: " + ", ".join(out["scenes"][n]["reasons"]) for n in bad])
        return out

    # -- phase 2: benchmarks ---------------------------------------------------------------------
    def phase_benchmark(self) -> dict:
        b = self.conf["benchmark"]
        folder = self.out / "benchmark"
        folder.mkdir(parents=True, exist_ok=True)
        runs, table, errors = [], [], []
        for scene, counts in b["scenes"].items():
            for n in counts:
                name = f"{scene}_{int(n)}"
                path = folder / f"{name}.json"
                args = [REPO / "recipes" / "benchmark.py", f"scene={scene}", f"num_envs={int(n)}", f"steps={int(b['steps'])}",
                        f"arch={self.arch}", f"max_warmup_steps={int(b['max_warmup_steps'])}", f"out={path}",
                        f"fast_compile={str(bool(self.cfg.fast_compile)).lower()}", f"hydra.run.dir={folder}"]
                if b["warmup_steps"] is not None:
                    args.append(f"warmup_steps={int(b['warmup_steps'])}")
                if self.arch not in GPU_ARCHS:
                    args += self.cpu_threads()
                run = {"scene": scene, "num_envs": int(n), **self.run(f"benchmark_{name}", args)}
                if "error" not in run:
                    run["result"] = result = json.loads(path.read_text())
                    table.append({k: result.get(k) for k in BENCH_KEYS})
                    if self.arch in GPU_ARCHS and result.get("arch") == "cpu":
                        run["error"] = "ran on the CPU, not on a GPU"
                if "error" in run:
                    errors.append(f"{name}: {run['error']}")
                runs.append(run)
        out = {"ok": not errors, "table": table, "runs": runs}
        if errors:
            out["error"] = "; ".join(errors)
        return out

    # -- phase 3: training -----------------------------------------------------------------------
    def phase_train(self) -> dict:
        t = self.conf["train"]
        folder = self.out / "train"
        run_dir = folder / "run"
        total = int(t["total_frames"])
        args = [REPO / "recipes" / "train.py", f"experiment={t['experiment']}", f"arch={self.arch}",
                f"device={self.device}", f"torch_threads={int(self.cfg.torch_threads)}",
                f"collector.total_frames={total}", f"collector.frames_per_batch={int(t['frames_per_batch'])}",
                f"collector.init_random_frames={int(t['init_random_frames'])}", f"collector.num_envs={int(t['num_envs'])}",
                f"collector.mode={t['collector_mode']}", f"eval.episodes={int(t['eval_episodes'])}",
                f"eval.num_envs={int(t['eval_num_envs'])}", f"eval.every_frames={total}",
                f"checkpoint.every_frames={total}", f"fast_compile={str(bool(self.cfg.fast_compile)).lower()}",
                "progress_bar=false", "plot=false", f"run_dir={run_dir}", f"hydra.run.dir={folder}",
                *self.cpu_threads(), *[str(o) for o in t["overrides"]]]
        out = self.run("train", args)
        out["run_dir"] = str(run_dir)
        if "error" not in out:
            summary = json.loads((run_dir / "summary.json").read_text())
            out["summary"] = {k: summary.get(k) for k in TRAIN_KEYS}
            if summary.get("frames") != total:
                out["error"] = f"trained {summary.get('frames')} frames, not {total}"
        out["ok"] = "error" not in out
        return out

    # -- all -------------------------------------------------------------------------------------
    def main(self) -> int:
        phases = list(self.cfg.phases)
        unknown = [p for p in phases if p not in PHASES]
        try:
            if unknown:
                raise PreflightError(f"unknown phases {unknown}; valid: {list(PHASES)}")
            if self.arch not in ("cpu",) + GPU_ARCHS:
                raise PreflightError(f"unknown arch {self.arch!r}; valid: cpu, cuda, gpu")
            t0 = time.perf_counter()
            self.report["environment"] = self.environment()
            self.preflight()
            self.report["preflight"]["wall_s"] = round(time.perf_counter() - t0, 2)
        except PreflightError as err:
            self.report["preflight"].update(ok=False, error=str(err))
            self.report["exit_code"] = 2
            path = self.write()
            print(f"gpu_check: {err}\ngpu_check: nothing was run; wrote {path}", file=sys.stderr, flush=True)
            return 2
        self.write()
        for phase in PHASES:
            if phase not in phases:
                continue
            t0 = time.perf_counter()
            print(f"gpu_check: phase {phase} ...", flush=True)
            try:
                result = getattr(self, f"phase_{phase}")()
            except Exception as err:  # noqa: BLE001 - recorded, the other phases still run
                result = {"ok": False, "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc()}
            result["wall_s"] = round(time.perf_counter() - t0, 2)
            self.report["phases"][phase] = result
            print(f"gpu_check: phase {phase} {'ok' if result['ok'] else 'FAILED: ' + str(result.get('error'))[:500]} "
                  f"({result['wall_s']} s)", flush=True)
            self.write()
        ok = all(r["ok"] for r in self.report["phases"].values())
        self.report.update(ok=ok, exit_code=0 if ok else 1)
        path = self.write()
        print(f"gpu_check: {'all phases passed' if ok else 'FAILED'}; wrote {path} ({self.report['wall_s']} s)", flush=True)
        return 0 if ok else 1


PHASES = ("agreement", "benchmark", "train")


def compare(a, b, prefix: str) -> dict:
    """Max abs differences of the arrays under ``prefix`` in two saved runs (particles: where
    active on both sides), the active-mask mismatch and the unstable envs of either side."""
    import numpy as np

    active_a, active_b = a[f"{prefix}/p_active"].astype(bool), b[f"{prefix}/p_active"].astype(bool)
    both = active_a & active_b
    out = {"max_abs": {}, "active_particles": int(both.sum()), "active_mismatch": int((active_a != active_b).sum()),
           "unstable": sorted(set(np.flatnonzero(a[f"{prefix}/unstable"]).tolist())
                              | set(np.flatnonzero(b[f"{prefix}/unstable"]).tolist()))}
    for key in CHECKED:
        name = f"{prefix}/{key}"
        if name not in a.files:
            continue
        x, y = a[name], b[name]
        if key.startswith("p_"):
            x, y = x[both], y[both]
        d = np.abs(x.astype(np.float64) - y.astype(np.float64))
        # None: a non-finite value on either side
        out["max_abs"][key] = (float(d.max()) if np.isfinite(d).all() else None) if d.size else 0.0
    return out


def hydra_main() -> int:
    import hydra

    code = {}

    @hydra.main(version_base=None, config_path="../conf", config_name="gpu_check")
    def main(cfg) -> None:
        code["rc"] = Check(cfg).main()

    main()
    return code.get("rc", 1)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--agreement-worker":
        agreement_worker(sys.argv[2])
    elif len(sys.argv) == 3 and sys.argv[1] == "--probe-taichi":
        probe_taichi(sys.argv[2])
    else:
        sys.exit(hydra_main())
