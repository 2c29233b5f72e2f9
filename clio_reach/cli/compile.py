"""``clio-reach compile``: a config's NLPs as compiled C in the cache, before the runs that use them.

A library in the cache (:mod:`clio_reach.jump.compiled`) serves every later run of its NLP
(but those with ``[ocp] compiled = false``), with the same results to the bit: a fresh ``clio-reach solve``
then skips IPOPT's derivative build (the 12 m jump of configs/experiments.toml: 0.43 s a
process against 0.77 s, bench_cli.py), and a sweep's workers start solving at once.  Compiling
takes ~20-40 s per NLP (a config has up to four: the fine and the screening transcription, near
the surfaces and far from them; with ``solver = "fatrop"`` fatrop's library of each too, about a
minute), once per NLP, CasADi version and compiler.
"""

from __future__ import annotations

import click

from ..errors import InputError


@click.command("compile")
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="TOML config (e.g. configs/experiments.toml).")
@click.option("--target", "targets", nargs=3, type=float, multiple=True, metavar="X Y Z",
              help="Only the NLPs that `clio-reach solve` of this target [m] uses (repeatable; default: "
                   "those of the config's sweep, of each value of its study, and of its [[experiments]]).")
@click.option("--from", "p0", nargs=3, type=float, default=None, metavar="X0 Y0 Z0",
              help="Lift-off point p0 [m] of the --target jumps (default: jump.p0_m).")
@click.option("--jobs", type=int, default=0, show_default="the machine's cores",
              help="Compilers run at a time.")
def compile_command(config_path, targets, p0, jobs):
    """Compile a config's NLPs into the cache (once, ~20 s each): later runs load them."""
    import dataclasses

    from ..config import load_config
    from ..jump.compiled import CACHE_ENV, cache_dir, cache_problem, compiler, foreground, working_compiler
    from ..config import check_jobs
    from ..sweeps.grid_chains import default_jobs
    from ..sweeps.runner import compile_nlps
    from . import checked_jump

    cfg = load_config(config_path)
    if p0 is not None and not targets:
        raise InputError("--from", list(p0), "only with --target X Y Z")
    if targets:
        for t in targets:
            p0_m = checked_jump(cfg, p0, t)   # --from, else the config's: the same for each
        work = [(cfg, tuple(p0_m), [list(t) for t in targets])]
    else:  # the sweep's NLPs (each study value's), then the experiments' (solved as `solve` does)
        if cfg.study is None:
            sweeps = [cfg]
        else:
            from ..sweeps.study import variant_configs

            sweeps = [c for _, c in variant_configs(cfg)]
        work = [(c, tuple(c.p0_m), None) for c in sweeps]
        by_p0: dict = {}
        for e in cfg.experiments:
            by_p0.setdefault(tuple(e.p0_m), []).append(list(e.target_m))
        work += [(cfg, p, ts) for p, ts in by_p0.items()]
    if working_compiler(notice=False) is None:
        raise InputError("CC", compiler(), "a C compiler on the PATH (the NLPs stay interpreted without one)")
    problem = cache_problem()
    if problem is not None:
        raise InputError(CACHE_ENV, str(cache_dir()), "a folder that can be created and written", problem)
    jobs_n = check_jobs(default_jobs(jobs), "--jobs")
    with foreground():   # here the compile is the job: wait for it
        # (each target's fine and screening NLP: `solve` screens as a sweep does)
        n = sum(compile_nlps(dataclasses.replace(c, ocp=dataclasses.replace(c.ocp, compiled=True)), ts, p0_m=p,
                             jobs=jobs_n) for c, p, ts in work)
    click.echo(f"{n} NLP(s) compiled; the config's NLPs are in {cache_dir()}, and later runs load them "
               "(unless [ocp] compiled = false)")
