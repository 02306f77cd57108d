#!/usr/bin/env python
"""Write the API reference, docs/reference/*.md, from the docstrings: Markdown that reads on GitHub as on the site.

    python scripts/api_reference.py [--out docs/reference] [--check]

Each page lists its modules in order, each with its docstring and then every name it offers
(its ``__all__``): the signature and the docstring of each function and class, and of each
public method a class defines. ``--check`` writes nothing and exits 1 naming the pages that
differ from what the docstrings say now (tests/test_api_reference.py runs it); after changing a
docstring, run the script and commit the pages. ``mkdocs build`` makes the site of docs/, these
pages included.
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import importlib
import inspect
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the package of this checkout, installed or not


LAYERS = ", ".join(
    f"[{name}]({page}.md)"
    for name, page in [
        ("public API", "public"),
        *((p, p) for p in ("theory", "scenarios", "simulation", "outputs", "studies")),
    ]
)
PAGES = {  # page: (title, introduction, modules)
    "public": (
        "Public API: `import mjconsensus as mc`",
        "Everything a headless script needs is at the package top (its `__all__`); see [the Python API "
        "page](../python-api.md) for how the pieces fit. Names are imported on first use, so `import "
        "mjconsensus` imports neither MuJoCo, rerun nor matplotlib. Each name is listed here with the module "
        "that defines it, whose page has it in full.",
        ["mjconsensus"],
    ),
    "theory": (
        "`mjconsensus.theory`: the mathematics",
        "numpy and scipy only; nothing else of the package.",
        [
            "mjconsensus.theory.graphs",
            "mjconsensus.theory.families",
            "mjconsensus.theory.schedules",
            "mjconsensus.theory.topology",
            "mjconsensus.theory.gains",
            "mjconsensus.theory.protocols",
            "mjconsensus.theory.robot",
            "mjconsensus.theory.conditions",
        ],
    ),
    "scenarios": (
        "`mjconsensus.scenarios`: scenarios and scenario files",
        "",
        [
            "mjconsensus.scenarios.types",
            "mjconsensus.scenarios.examples",
            "mjconsensus.scenarios.conditions",
            "mjconsensus.scenarios.loader",
            "mjconsensus.scenarios.writer",
            "mjconsensus.scenarios.fields",
            "mjconsensus.scenarios.arm_models",
            "mjconsensus.scenarios.user_code",
        ],
    ),
    "simulation": (
        "`mjconsensus.simulation`: the engines",
        "",
        [
            "mjconsensus.simulation.runner",
            "mjconsensus.simulation.request",
            "mjconsensus.simulation.limits",
            "mjconsensus.simulation.trajectory",
            "mjconsensus.simulation.result",
            "mjconsensus.simulation.reference",
            "mjconsensus.simulation.interface",
            "mjconsensus.simulation.controllers",
            "mjconsensus.simulation.session",
            "mjconsensus.simulation.stepper",
            "mjconsensus.simulation.stages",
            "mjconsensus.simulation.arms_world",
            "mjconsensus.simulation.arm_files",
            "mjconsensus.simulation.world_spec",
            "mjconsensus.simulation.world_rewrite",
            "mjconsensus.simulation.mujoco_engine",
            "mjconsensus.simulation.native",
            "mjconsensus.simulation.native_fields",
            "mjconsensus.simulation.memory",
        ],
    ),
    "env": (
        "`mjconsensus.env`: the environments",
        "The arms as dm_env, Gymnasium and PettingZoo environments ([environments](../environments.md)).",
        [
            "mjconsensus.env.dm",
            "mjconsensus.env.gym",
            "mjconsensus.env.multi",
            "mjconsensus.env.policies",
            "mjconsensus.env.core",
            "mjconsensus.env.registration",
        ],
    ),
    "outputs": (
        "`mjconsensus.outputs`: what a finished run writes",
        "",
        [
            "mjconsensus.outputs.summary",
            "mjconsensus.outputs.registry",
            "mjconsensus.outputs.writers",
            "mjconsensus.outputs.trajectory_file",
            "mjconsensus.outputs.paths",
            "mjconsensus.outputs.figures",
            "mjconsensus.outputs.recording",
            "mjconsensus.outputs.live",
            "mjconsensus.outputs.video",
            "mjconsensus.outputs.scene3d",
        ],
    ),
    "studies": (
        "`mjconsensus.studies`: many runs, one question",
        "",
        [
            "mjconsensus.studies.bench",
            "mjconsensus.studies.compare",
            "mjconsensus.studies.sweep",
            "mjconsensus.studies.sweep_run",
            "mjconsensus.studies.sweep_report",
            "mjconsensus.studies.sweep_bench",
            "mjconsensus.studies.validation_bench",
            "mjconsensus.studies.env_bench",
        ],
    ),
}
GENERATED = "<!-- Generated by scripts/api_reference.py from the docstrings: edit those, then run it. -->"


def render(page: str) -> str:
    """The Markdown of ``page`` (a key of :data:`PAGES`)."""
    title, intro, modules = PAGES[page]
    out = [GENERATED, "", f"# {title}", ""]
    if intro:
        out += [intro, ""]
    out += [f"The reference, a page a layer: {LAYERS}.", ""]
    for name in modules:
        out += _public(name) if name == "mjconsensus" else _module(name)
    return "\n".join(out).rstrip() + "\n"


def _public(name: str) -> list[str]:
    """The package top: each name of ``__all__`` with a line of its docstring and where it is defined."""
    pkg = importlib.import_module(name)
    out = [*_text(inspect.getdoc(pkg) or ""), "", "| name | what | defined in |", "|---|---|---|"]
    for attr in pkg.__all__:
        obj = getattr(pkg, attr)
        where = getattr(obj, "__module__", None) or name
        first = _first_line(inspect.getdoc(obj) or "") if callable(obj) else ""
        out.append(f"| `{attr}` | {first.replace('|', '/')} | `{where}` |")
    return [*out, ""]


def _module(name: str) -> list[str]:
    mod = importlib.import_module(name)
    out = [f"## `{name}`", "", *_text(inspect.getdoc(mod) or ""), ""]
    for attr in getattr(mod, "__all__", [a for a in vars(mod) if not a.startswith("_")]):
        obj = getattr(mod, attr)
        if inspect.isclass(obj):
            out += _class(attr, obj)
        elif callable(obj):
            out += [f"### `{attr}{_signature(obj)}`", "", *_text(inspect.getdoc(obj) or ""), ""]
        elif not inspect.ismodule(obj):
            out += [f"### `{attr}`", "", f"`{_value(obj)}`", ""]
    return out


def _class(name: str, cls: type) -> list[str]:
    kind = "enum" if issubclass(cls, enum.Enum) else "dataclass" if dataclasses.is_dataclass(cls) else "class"
    bases = [b.__name__ for b in cls.__bases__ if b is not object and not issubclass(cls, enum.Enum)]
    sig = _signature(cls).removesuffix(" -> None") if kind != "enum" else ""
    head = f"### {kind} `{name}{sig}`"
    out = [head + (f" ({', '.join(bases)})" if bases else ""), "", *_text(inspect.getdoc(cls) or ""), ""]
    if kind == "enum":
        out += [", ".join(f"`{m.name}`" for m in cls), ""]  # type: ignore[attr-defined]
        return out
    for attr, member in vars(cls).items():
        if attr.startswith("_") or not (callable(member) or isinstance(member, (property, classmethod, staticmethod))):
            continue
        func = member.fget if isinstance(member, property) else getattr(member, "__func__", member)
        doc = inspect.getdoc(func) or ""
        sig = "" if isinstance(member, property) else _signature(func, drop_self=not isinstance(member, staticmethod))
        label = "property " if isinstance(member, property) else ""
        out += [f"#### {label}`{name}.{attr}{sig}`", "", *_text(doc), ""]
    return out


def _signature(obj, *, drop_self: bool = False) -> str:
    """``(a: int, *, b: str = 'x') -> float`` with annotations as written (no quotes) and no object addresses."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return "(...)"
    params = list(sig.parameters.values())
    if drop_self and params and params[0].name in ("self", "cls"):
        params = params[1:]
    parts, star = [], False
    for p in params:
        if p.kind is p.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        text = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "") + p.name
        star = star or p.kind is p.VAR_POSITIONAL
        if p.annotation is not p.empty:
            text += f": {_annotation(p.annotation)}"
        if p.default is not p.empty:
            text += f" = {_value(p.default)}"
        if p.kind is p.POSITIONAL_ONLY:
            text += ", /" if p is [q for q in params if q.kind is q.POSITIONAL_ONLY][-1] else ""
        parts.append(text)
    ret = "" if sig.return_annotation is sig.empty else f" -> {_annotation(sig.return_annotation)}"
    return f"({', '.join(parts)}){ret}"


def _annotation(a) -> str:
    return a if isinstance(a, str) else inspect.formatannotation(a)


def _value(v) -> str:
    text = repr(v)
    text = re.sub(r" at 0x[0-9a-f]+", "", text)
    text = " ".join(text.split())
    return text if len(text) <= 100 else text[:97] + "..."


_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`")
_SECTION = re.compile(r"^(Args|Arguments|Attributes|Returns|Raises|Yields|Parameters)(:)\s*(.*)$")


def _text(doc: str) -> list[str]:
    """A docstring as Markdown: roles as code, Google sections as lists, ``::`` blocks as code."""
    doc = _ROLE.sub(lambda m: f"``{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}``", doc)
    lines, out, i = doc.splitlines(), [], 0
    while i < len(lines):
        line = lines[i]
        section = _SECTION.match(line)
        if section and (section.group(3) == "" or i + 1 < len(lines) and lines[i + 1].startswith(" ")):
            out.append(f"**{section.group(1)}:** {section.group(3)}".rstrip())
            out.append("")
            i += 1
            while i < len(lines) and (lines[i].startswith(" ") or not lines[i].strip()):
                if not lines[i].strip():
                    if i + 1 < len(lines) and lines[i + 1].startswith(" "):
                        i += 1
                        continue
                    break
                item = lines[i].strip()
                if len(lines[i]) - len(lines[i].lstrip()) <= 2 and re.match(r"^[\w*, ]+( \(.*?\))?:", item):
                    key, rest = item.split(":", 1)
                    out.append(f"- `{key.strip()}`:{rest}")
                else:
                    out[-1] += " " + item
                i += 1
            out.append("")
            continue
        if line.rstrip().endswith("::"):
            out.append(line.rstrip()[:-1])  # "Example::" -> "Example:"
            i += 1
            while i < len(lines) and not lines[i].strip():
                i += 1
            block = []
            while i < len(lines) and (lines[i].startswith(" ") or not lines[i].strip()):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            indent = min(len(b) - len(b.lstrip()) for b in block if b.strip()) if block else 0
            out += ["", "```", *(b[indent:] for b in block), "```", ""]
            continue
        out.append(line)
        i += 1
    return out


def _first_line(doc: str) -> str:
    first = " ".join(doc.split("\n\n")[0].split())
    return _ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`", first)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "reference", help="the folder of the pages")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is not up to date")
    args = p.parse_args(argv)
    stale = []
    for page in PAGES:
        path = args.out / f"{page}.md"
        text = render(page)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
            continue
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"written: {path}")
    if stale:
        print(f"not up to date (run python scripts/api_reference.py): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
