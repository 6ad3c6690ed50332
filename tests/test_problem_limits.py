"""Problem files that would turn the reader against its user: an alias bomb ("billion laughs"),
an alias inside itself, deep nesting. Each is refused while it is read, before anything is built
from it, as one line naming the file (exit 2); anchors as problem files use them still work."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import yaml
from mountopt.model.problem import ProblemError, parse_yaml

from mountopt.cli import EXIT_INPUT

NVH = """name: anchors
bodies:
  engine: {mass_kg: 120, cg_mm: [0, 0, 0], inertia_kg_m2: [4, 5, 4]}
elements:
  front: {body: engine, point_mm: [300, 100, 0], rates_n_per_mm: &rates [100, 100, 100]}
  rear: {body: engine, point_mm: [-200, 100, 50], rates_n_per_mm: *rates}
  side: {body: engine, point_mm: [0, -250, 0], rates_n_per_mm: *rates}
"""


def bomb(levels: int = 9, fan: int = 9) -> str:
    """The classic alias bomb: each level lists the one before `fan` times, so the last names
    fan**levels strings while the text stays a few hundred bytes."""
    lines = ["a0: &a0 [" + ",".join(['"lol"'] * fan) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * fan) + "]")
    return "\n".join(lines) + "\n"


def test_the_bomb_is_refused_with_its_expansion_counted():
    text = bomb()
    assert len(text.encode()) < 450
    # independent count: level 0 is a list of 9 strings (10 nodes), level k a list of 9 copies
    # of level k-1; the root mapping adds itself and its 9 keys. Written: root, 9 keys, 9
    # lists, 9 strings.
    sizes = [10]
    for _ in range(8):
        sizes.append(1 + 9 * sizes[-1])
    extra = 1 + 9 + sum(sizes) - (1 + 9 + 9 + 9)
    with pytest.raises(ProblemError) as err:
        parse_yaml(text, "bomb.yaml")
    assert f"expand to {extra:.3g} more nodes" in str(err.value), (extra, err.value)


@pytest.mark.parametrize("text, words", [
    (bomb(), "its aliases (*name) expand to"),
    ("name: x\nbodies: &a {engine: [*a]}\n", "makes it endless"),
    ("name: x\nlist: &l [1, [2, *l]]\n", "makes it endless"),
    # an alias that is shallow where it is written but deep where it is used
    ("a: &a " + "[" * 20 + "]" * 20 + "\nb: " + "[" * 20 + "*a" + "]" * 20 + "\n",
     "nested deeper than 32 levels"),
])
def test_refused_while_reading(text, words):
    with pytest.raises(ProblemError) as err:
        parse_yaml(text, "bad.yaml")
    assert str(err.value).startswith("bad.yaml: line ") and words in str(err.value), err.value


def test_aliases_within_the_budget_are_accepted():
    data = parse_yaml(NVH, "ok.yaml")
    assert data["elements"]["side"]["rates_n_per_mm"] == [100, 100, 100]
    # ~9000 extra nodes from aliases: under the budget, read as written
    text = "a: &a [" + ", ".join(["1"] * 90) + "]\nb: [" + ", ".join(["*a"] * 99) + "]\n"
    assert parse_yaml(text, "ok.yaml")["b"][98] == [1] * 90


def test_the_deep_location_is_the_deep_node():
    text = "name: deep\nok: 1\nx:\n  - " + "[" * 40 + "]" * 40 + "\n"
    with pytest.raises(ProblemError) as err:
        parse_yaml(text, "deep.yaml")
    assert "deep.yaml: line 4" in str(err.value)


@pytest.mark.parametrize("text", [bomb(), "name: x\nbodies: &a {engine: [*a]}\n"])
def test_the_command_line_exits_2_naming_the_file(tmp_path, text):
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "mountopt", "modes", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    elapsed = time.monotonic() - start
    assert done.returncode == EXIT_INPUT, done.stderr
    assert done.stderr.startswith(f"error: {path}: line 1") and done.stderr.count("\n") == 1
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()
    print(f"refused in {elapsed:.2f} s (process start included)")


def test_the_shipped_anchors_still_expand_as_yaml_does():
    # independent reference: PyYAML's own safe loader on the same text
    text = NVH
    assert parse_yaml(text, "ok.yaml") == yaml.safe_load(text)
