"""The package's shape: an acyclic import graph, no torch or policies inside duet_envs, and a
registry in which every task brings all of its facts."""

from __future__ import annotations

import ast
from pathlib import Path

import gymnasium as gym
import pytest

from duet_envs.registration import ENV_IDS, TASKS, load, make_task

PACKAGE = Path(__file__).resolve().parents[1] / "duet_envs"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _import_graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(module -> duet_envs modules it imports, module -> every top-level package it imports),
    counting imports anywhere in the file (inside functions too: a lazy import is still a
    dependency)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    edges: dict[str, set[str]] = {m: set() for m in modules}
    tops: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[:len(base) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module
                targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in modules else stem for a in node.names]
            for target in targets:
                tops[name].add(target.split(".")[0])
                if target in modules and target != name:
                    edges[name].add(target)
    return edges, tops


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_import_graph_has_no_cycle():
    edges, _ = _import_graph()
    assert len(edges) > 40  # the walk found the package
    cycle = _cycle(edges)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_duet_envs_never_imports_torch_or_the_policies_package():
    _, tops = _import_graph()
    offenders = {m: sorted(t & {"torch", "torchvision", "duet_policies", "policies"}) for m, t in tops.items()}
    assert {m: t for m, t in offenders.items() if t} == {}


@pytest.mark.parametrize("task", list(TASKS))
def test_every_task_brings_its_facts(task):
    cls = make_task(task)
    assert cls.name == task
    assert cls.description and cls.description.endswith(".")
    assert cls.human_episode_seconds == pytest.approx(cls.episode_seconds / 1.5, abs=0.34)
    batch, history, horizon = cls.paper_act
    assert batch > 0 and history > 0 and horizon > 0
    assert all(t > 0 for t in cls.paper_amortised_seconds)
    assert len(cls.role_rotation_deg) == 2 and all(len(r) == 3 for r in cls.role_rotation_deg)
    position, target = cls.master_camera
    assert len(position) == 3 and len(target) == 3
    assert len(cls.working_yaw) == 2 and all(isinstance(float(y), float) for y in cls.working_yaw)
    assert gym.spec(ENV_IDS[task]).max_episode_steps == cls.clip_steps() == round(cls.episode_seconds * 10)
    # The expert and the human plan resolve to classes (import strings, resolved here).
    assert callable(load(cls.expert))
    assert cls.human_plan is not None and callable(load(cls.human_plan))
    # A variant is its task with other objects: a policy learned on the task acts on it unchanged.
    if cls.variant_of is not None:
        base = make_task(cls.variant_of)
        assert base.variant_of is None and issubclass(cls, base) and cls.name.startswith(base.name + "-")
        assert cls.object_names == base.object_names and cls.clip_steps() == base.clip_steps()
