"""The README's examples are real: its score tour is a shipped example that compiles."""

from pathlib import Path

from drumc.compiler import compile_file
from drumc.frontend import program_from_text
from drumc.lang.parser import parse_orchestra
from drumc.lang.resolve import resolve_orchestra

ROOT = Path(__file__).resolve().parent.parent


def code_blocks(text: str) -> list[str]:
    blocks, current = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            if current is None:
                current = []
            else:
                blocks.append("\n".join(current) + "\n")
                current = None
        elif current is not None:
            current.append(line)
    return blocks


BLOCKS = code_blocks((ROOT / "README.md").read_text(encoding="utf-8"))


def test_the_readme_starts_with_exactly_two_setup_commands():
    commands = BLOCKS[0].splitlines()
    assert len(commands) == 2
    assert "drumc build scores/alive.drum -o out/" in commands[0]
    assert "[test" in commands[1] and commands[1].endswith("pytest")


def test_the_score_tour_is_the_tour_example_and_it_compiles():
    tour = next(b for b in BLOCKS if b.startswith("; scores/examples/tour.drum"))
    path = ROOT / "scores" / "examples" / "tour.drum"
    assert path.read_text(encoding="utf-8") == tour
    stream = compile_file(path)
    assert len(stream.onsets) > 0
    program = program_from_text(tour, "tour.drum")
    assert {"motif", "reverse"} <= set(tour.split()) and len(program.notes) == 20


def test_the_orchestra_sketch_resolves():
    sketch = next(b for b in BLOCKS if b.startswith("stick miniball"))
    orchestra = resolve_orchestra(parse_orchestra(sketch, "sketch.orc"))
    assert {"l2h_pp", "l2h_f", "pulse"} <= set(orchestra.strokes)
