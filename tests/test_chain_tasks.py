"""How a sweep hands its chains to the workers: tasks of a few consecutive targets (runner.CHAIN_TASK_TARGETS),
each ending where branches start, and a failed task's targets planned again one per task."""

from pathlib import Path

from clio_reach.config import load_config
from clio_reach.sweeps import runner
from clio_reach.sweeps.grid_chains import make_chains, sweep_axes

ROOT = Path(__file__).resolve().parents[1]


def _runs():
    cfg = load_config(ROOT / "configs" / "paper.toml")
    chains, _ = make_chains(cfg, *sweep_axes(cfg)[:3])
    roots, runs = runner._chain_runs(chains, set(range(len(chains))), {})
    return chains, roots, runs


def _at(run, p) -> int:
    """The index of the target ``p`` (one of ``run.targets``, the same object) in its chain."""
    return next(i for i, q in enumerate(run.targets) if q is p)


def _drive(roots, fail=lambda task: False):
    """Run the tasks in order as a client would (results are placeholders); ``fail(task)``: the
    task is lost instead.  Returns the tasks in the order they were handed out."""
    handed, queue, finished = [], [run.next_task() for run in roots], []
    while queue:
        task = queue.pop(0)
        handed.append(task)
        if fail(task):
            more = [task.chain.one_at_a_time(task)] if task.n > 1 else task.chain.advance([("lost", None)], "s", finished.append)
        else:
            more = task.chain.advance([(tuple(p), None) for p in task.payload], "s", finished.append)
        queue = list(more) + queue
    return handed, finished


def test_chain_tasks_hold_a_few_targets_and_end_where_branches_start():
    chains, roots, runs = _runs()
    handed, finished = _drive(roots)
    k = runner.CHAIN_TASK_TARGETS
    assert k > 1
    assert all(1 <= t.n <= k for t in handed)
    for t in handed:  # only a task's last target may have branches starting after it
        i0 = _at(t.chain, t.payload[0])
        assert not any(i in t.chain.children for i in range(i0, i0 + t.n - 1))
    assert len(finished) == len(runs)
    for run in runs:  # every target planned once, in chain order
        assert [r for r, _ in run.results] == [tuple(p) for p in run.targets]
    assert sum(t.n for t in handed) == sum(len(c.targets) for c in chains)
    assert len(handed) < 0.4 * sum(len(c.targets) for c in chains)  # 2268 targets in 648 tasks


def test_a_failed_task_of_several_targets_is_planned_again_one_target_per_task():
    chains, roots, runs = _runs()
    k = runner.CHAIN_TASK_TARGETS
    culprit = next(run for run in runs if run.children == {} and len(run.targets) > k).targets[1]
    failed = []

    def fail(task):
        if any(p is culprit for p in task.payload):
            failed.append(task)
            return True
        return False

    handed, _ = _drive(roots, fail)
    # the task of k targets, then the culprit alone; nothing else failed
    assert [t.n for t in failed] == [k, 1]
    run = failed[0].chain
    i0 = _at(run, failed[0].payload[0])
    after = [t for t in handed if t.chain is run and _at(run, t.payload[0]) >= i0]
    assert after[0] is failed[0]
    assert [t.n for t in after[1:k + 1]] == [1] * k   # its targets again, one per task ...
    assert after[k + 1].n == min(k, len(run.targets) - i0 - k)  # ... then tasks of k again
    assert not failed[0].settles
    rows = [r for r, _ in run.results]
    assert rows.count("lost") == 1 and rows[_at(run, culprit)] == "lost"
    assert len(rows) == len(run.targets)
