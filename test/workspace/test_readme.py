"""The README's examples run as written, its commands exist, and the docs' links resolve."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = [README, *sorted((ROOT / "docs").glob("*.md"))]
LAUNCH_FILE = ROOT / "src/cipm_bringup/launch/walk.launch.py"


def python_blocks() -> list[str]:
    """Every fenced ```python block of the README."""
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def shell_commands() -> list[list[str]]:
    """Every command of the README's ```sh blocks, as tokens (comments and line joins removed)."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            tokens = shlex.split(line.replace("<bag>", "BAG"), comments=True)
            if tokens:
                commands.append(tokens)
    return commands


def console_scripts() -> dict[tuple[str, str], Path]:
    """(package, executable) -> the module file of every console script in src/*/setup.py."""
    scripts = {}
    for setup in ROOT.glob("src/*/setup.py"):
        package = setup.parent.name
        for name, module in re.findall(r'"(\w+) = ([\w.]+):main"', setup.read_text()):
            scripts[(package, name)] = setup.parent / (module.replace(".", "/") + ".py")
    return scripts


def options(tokens: list[str]) -> list[str]:
    """The program's long options of a command line (``--name``), up to ``--ros-args``."""
    if "--ros-args" in tokens:
        tokens = tokens[: tokens.index("--ros-args")]
    return [t.split("=")[0] for t in tokens if t.startswith("--")]


def check_options(tokens: list[str], source: Path) -> None:
    """Every long option of the command is declared in the program that parses it."""
    text = source.read_text(encoding="utf-8")
    for option in options(tokens):
        assert f'"{option}"' in text, f"{shlex.join(tokens)}: {option} is not in {source.name}"


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of every heading of a Markdown file (outside code blocks)."""
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return {github_anchor(h) for h in re.findall(r"^#+ (.+)$", text, re.M)}


def test_readme_has_a_library_example() -> None:
    """The README documents the library with at least one Python example."""
    assert python_blocks()


def test_readme_python_examples_run(capsys) -> None:  # type: ignore[no-untyped-def]
    """Each Python block executes without error and prints its result."""
    for block in python_blocks():
        exec(compile(block, str(README), "exec"), {})  # noqa: S102
    out = capsys.readouterr().out
    assert "mean steady-step W" in out
    assert "offline walk:" in out and "ok=True" in out


def test_readme_commands_exist() -> None:
    """Each README command names a target, executable, script or launch argument that exists.

    Makefile targets and variables, console scripts of src/*/setup.py (with the options their
    module parses), bench scripts (with their options), config files and the launch file's
    arguments.
    """
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    scripts = console_scripts()
    executables = {name: source for (_, name), source in scripts.items()}
    launch = LAUNCH_FILE.read_text(encoding="utf-8")
    checked = 0
    for tokens in shell_commands():
        head = tokens[0]
        line = shlex.join(tokens)
        if head == "make":
            for word in tokens[1:]:
                name, _, _ = word.partition("=")
                if "=" in word:
                    assert f"$(or $({name})" in makefile, f"{line}: {name} is not read by make"
                else:
                    assert re.search(rf"^{word}:", makefile, re.M), f"{line}: no target {word}"
        elif head.startswith(".venv/bin/"):
            name = head.removeprefix(".venv/bin/")
            if name == "python":
                script = ROOT / tokens[1]
                assert script.is_file(), f"{line}: no {tokens[1]}"
                check_options(tokens[2:], script)
            elif name != "dask":  # the Dask command line, from requirements.txt
                assert name in executables, f"{line}: no console script {name}"
                check_options(tokens[1:], executables[name])
        elif tokens[:2] == ["ros2", "run"]:
            package, executable = tokens[2], tokens[3]
            assert (package, executable) in scripts, f"{line}: {package} has no {executable}"
            check_options(tokens[4:], scripts[(package, executable)])
            for i, word in enumerate(tokens):
                if word == "--params-file":
                    config = tokens[i + 1].rsplit("/config/", 1)[1]
                    assert (ROOT / "config" / config).is_file(), f"{line}: no config/{config}"
        elif tokens[:2] == ["ros2", "launch"]:
            assert tokens[2:4] == ["cipm_bringup", LAUNCH_FILE.name], line
            for word in tokens[4:]:
                argument = word.split(":=")[0]
                assert f'"{argument}"' in launch, f"{line}: no launch argument {argument}"
        else:
            continue
        checked += 1
    assert checked >= 30


def test_readme_runner_parameters_name_nodes() -> None:
    """Each ``-p NODE:NAME:=VALUE`` of a README command names one of the suite's nodes."""
    nodes = {name for (_, name) in console_scripts() if name.endswith("_node")}
    for tokens in shell_commands():
        for flag, value in zip(tokens, tokens[1:], strict=False):
            if flag == "-p" and ":=" in value and ":" in value.split(":=")[0]:
                assert value.split(":")[0] in nodes, shlex.join(tokens)


def test_docs_links_resolve() -> None:
    """Every relative link of the README and docs/ resolves: its file and its heading exist."""
    for doc in DOCS:
        text = re.sub(r"```.*?```", "", doc.read_text(encoding="utf-8"), flags=re.S)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            linked = (doc.parent / path).resolve() if path else doc
            assert linked.exists(), f"{doc.name}: {target} does not exist"
            if anchor:
                assert anchor in anchors(linked), f"{doc.name}: no heading for {target}"
