"""Benchmark results as data: one dated JSON line per benchmark run, and the page that shows them.

``record(benchmark, figures)`` appends to ``benchmarks/results.jsonl`` one line
``{"date", "commit", "cpu", "python", "torch", "benchmark", "figures", ...}``: the UTC date, the
short commit (``+dirty`` when tracked files other than the results differ from it, ``unknown``
outside git), the CPU model with its core count and vector extensions, the Python and torch
versions, the benchmark's name and its figures (a dict or a list of dicts, one per printed line).

``python -m benchmarks.results`` (or ``python benchmarks/results.py``) rebuilds
``docs/benchmarks.md`` from that file: per benchmark name, its latest record as a table.
A variant of a benchmark (another preset, another policy set) is recorded under its own name,
so that the page keeps one latest record of each.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results.jsonl"
PAGE = ROOT / "docs" / "benchmarks.md"
HEADER_KEYS = ("date", "commit", "cpu", "python", "torch", "benchmark", "figures")
# files a benchmark run itself changes: they do not make the measured code dirty
_OWN_FILES = ("benchmarks/results.jsonl", "docs/benchmarks.md")
# figure columns shown last in a table: where a row came from, not what it measured
_LAST_COLUMNS = ("run", "commit", "note")
# /proc/cpuinfo flags worth naming: the kernels' speed depends on them (agents/kernels/README.md)
_CPU_FLAGS = (("avx512f", "AVX-512"), ("avx512_bf16", "AVX512-BF16"), ("amx_bf16", "AMX-BF16"))


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def commit() -> str:
    """``git rev-parse --short HEAD``, ``+dirty`` if tracked files differ; ``unknown`` outside git."""
    head = _git("rev-parse", "--short", "HEAD")
    if not head:
        return "unknown"
    excludes = [f":(exclude){p}" for p in _OWN_FILES]
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", *excludes)
    return head + ("+dirty" if status else "")


def cpu() -> str:
    """``"<model> (<n> cores[, AVX-512, AVX512-BF16, ...])"`` from /proc/cpuinfo, else ``platform``."""
    model, flags = None, set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model is None:
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    model = model or platform.processor() or platform.machine() or "unknown CPU"
    extras = [name for flag, name in _CPU_FLAGS if flag in flags]
    return f"{model} ({', '.join([f'{os.cpu_count()} cores', *extras])})"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def record(
    benchmark: str,
    figures: dict | list[dict],
    path: str | Path = RESULTS,
    *,
    args: dict | None = None,
    **fields: Any,
) -> dict:
    """Append one record of ``benchmark``'s ``figures`` to ``path`` and return it.

    ``args``: the command's options, stored beside the figures. ``fields``: further keys (e.g.
    ``source`` for a transcribed measurement); they may also replace the header's own keys
    (``date``, ``commit``, ``cpu``, ...) when a record is written for an earlier measurement.
    The line is written with one ``write`` on a file opened for appending.
    """
    rec: dict[str, Any] = {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),  # noqa: UP017 - Python 3.10
        "commit": commit(),
        "cpu": cpu(),
        "python": platform.python_version(),
        "torch": _version("torch"),
        "benchmark": benchmark,
        "figures": figures,
    }
    if args is not None:
        rec["args"] = args
    rec.update(fields)
    data = (json.dumps(rec, default=str) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        written = os.write(fd, data)
        while written < len(data):  # only on a short write (a full disk, a signal)
            written += os.write(fd, data[written:])
    finally:
        os.close(fd)
    return rec


def add_record_options(ap: argparse.ArgumentParser, name: str) -> None:
    """A benchmark's ``--no-record`` and ``--record-as NAME`` options."""
    ap.add_argument("--no-record", action="store_true", help=f"do not append the figures to {RESULTS.name}")
    ap.add_argument(
        "--record-as",
        default=name,
        metavar="NAME",
        help="benchmark name of the record (default: %(default)s); the page shows the latest record "
        "per name, so give a variant (another preset, other policies) its own",
    )


def record_lines(
    args: argparse.Namespace, figures: dict | list[dict], path: str | Path = RESULTS
) -> dict | None:
    """``record`` a benchmark's printed lines under ``args.record_as`` with its other options,
    unless ``args.no_record``."""
    if args.no_record:
        return None
    options = {k: v for k, v in vars(args).items() if k not in ("no_record", "record_as")}
    rec = record(args.record_as, figures, path, args=options)
    print(
        f"recorded as {args.record_as!r} in {path}; `python -m benchmarks.results` rebuilds "
        f"{PAGE.relative_to(ROOT)}",
        file=sys.stderr,
    )
    return rec


def load(path: str | Path = RESULTS) -> list[dict]:
    """Every record of ``path`` in file order (blank lines skipped)."""
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def latest(records: list[dict]) -> dict[str, dict]:
    """Per benchmark name, its record of the latest date (the later line on equal dates)."""
    best: dict[str, tuple[str, int, dict]] = {}
    for i, rec in enumerate(records):
        key = (str(rec.get("date", "")), i)
        name = rec["benchmark"]
        if name not in best or key > best[name][:2]:
            best[name] = (*key, rec)
    return {name: best[name][2] for name in sorted(best)}


def _flat(row: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, list | tuple):
        return ", ".join(_cell(x) for x in v)
    return str(v).replace("|", "\\|").replace("\n", " ")


def table(figures: dict | list[dict]) -> str:
    """A Markdown table of one record's figures: one row per dict, columns in order of appearance."""
    rows = [_flat(r) for r in (figures if isinstance(figures, list) else [figures])]
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    cols.sort(key=lambda c: c in _LAST_COLUMNS)  # stable: provenance columns last
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def render(records: list[dict], source: str = "benchmarks/results.jsonl") -> str:
    """The page: a generated-file header, then per benchmark its latest record and figures."""
    parts = [
        "# Benchmark results",
        "",
        f"Generated by `python -m benchmarks.results` from `{source}` ({len(records)} records); "
        "do not edit by hand. Each benchmark run appends one dated record to that file (see "
        "`benchmarks/results.py`); this page shows the latest record of each benchmark, the file "
        "keeps all of them.",
    ]
    for name, rec in latest(records).items():
        script = ROOT / "benchmarks" / f"{name.split()[0]}.py"
        parts += ["", f"## {name}", ""]
        meta = f"{rec.get('date')}, commit `{rec.get('commit')}`, {rec.get('cpu')}"
        versions = ", ".join(f"{k} {rec[k]}" for k in ("python", "torch") if rec.get(k))
        parts.append(meta + (f", {versions}" if versions else "") + ".")
        if script.exists():
            parts.append(f"Measured by `python benchmarks/{script.name}`.")
        if rec.get("args"):
            parts.append(f"Options: `{json.dumps(rec['args'], default=str)}`.")
        for key in sorted(set(rec) - set(HEADER_KEYS) - {"args"}):
            parts.append(f"{key.capitalize()}: {_cell(rec[key])}.")
        parts += ["", table(rec["figures"])]
    return "\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Rebuild the page from the results file."""
    ap = argparse.ArgumentParser(description="Rebuild docs/benchmarks.md from benchmarks/results.jsonl.")
    ap.add_argument("--results", default=str(RESULTS), help="the JSON-lines file (default: %(default)s)")
    ap.add_argument("--out", default=str(PAGE), help="the page to write (default: %(default)s)")
    a = ap.parse_args(argv)
    results = Path(a.results)
    try:
        shown = results.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        shown = str(results)
    Path(a.out).write_text(render(load(results), shown), encoding="utf-8")
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
