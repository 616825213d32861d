"""The README and docs/ stay true to the code: every ``make`` target they name exists in
the Makefile, every option they give a command line is one its parser accepts, every
relative link reaches a file (and heading) of the repository, and the README stays
short.  Each check is a function that returns the problems it finds; the tests below it
show that each one does find them."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAKEFILE = ROOT / "Makefile"
MAX_README_LINES = 170
# Named in the README's Development section; being added to the Makefile.  Each is
# checked like every other target as soon as the Makefile has it (until then: xfail).
PENDING_TARGETS = ("help", "lint", "test-fast")
# Pages whose bare options (a code span that starts with --) belong to one command line:
# "sphbench" (any subcommand) or a module's own (python -m MODULE).  protocol.md is left
# out: it names asv's options beside the report's.
BARE_OPTIONS_OF = {
    "README.md": "sphbench",
    "cli.md": "sphbench",
    "model.md": "sphbench",
    "drivers.md": "sphbench",
    "accuracy.md": "sphbench",
    "gpu.md": "sphbench",
    "sweeps.md": "sph_core.study.sweep",
    "tests.md": "sph_core.study.sweep",
    "peers.md": "sph_core.peers.study",
}


def pages() -> dict[str, str]:
    """Path relative to the repository -> text, for README.md and docs/*.md."""
    files = [README, *sorted((ROOT / "docs").glob("*.md"))]
    return {f.relative_to(ROOT).as_posix(): f.read_text(encoding="utf-8") for f in files}


# ---------------------------------------------------------------- reading Markdown
FENCE = re.compile(r"^\s*(```|~~~)")
SPAN = re.compile(r"(?<!`)(`+)(?!`)(.+?)(?<!`)\1(?!`)", re.S)


def split_markdown(text: str) -> tuple[list[str], str]:
    """(the lines of the fenced code blocks, the prose with the fences blanked)."""
    code, prose, fenced = [], [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            prose.append("")
        elif fenced:
            code.append(line)
            prose.append("")
        else:
            prose.append(line)
    return code, "\n".join(prose)


def code_fragments(text: str) -> list[str]:
    """Every piece of code a page shows: each line of a fenced block and each inline code
    span (whitespace folded, so a span may wrap), cut at shell separators and comments."""
    code, prose = split_markdown(text)
    fragments = code + [" ".join(m.group(2).split()) for m in SPAN.finditer(prose)]
    out = []
    for f in fragments:
        out += [p for p in re.split(r"\s\|\s|;|&&|\s#\s?", f) if p.strip()]
    return out


def inline_spans(text: str) -> list[str]:
    _, prose = split_markdown(text)
    return [" ".join(m.group(2).split()) for m in SPAN.finditer(prose)]


OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


# ---------------------------------------------------------------- make targets
def makefile_targets(text: str) -> set[str]:
    """The explicit targets of a Makefile's rules (not variables, not special targets)."""
    targets = set()
    for line in text.splitlines():
        m = re.match(r"^([^\s:#=][^:#=]*?)\s*::?(?!=)", line)
        if m:
            targets.update(t for t in m.group(1).split() if not t.startswith(".") and "$" not in t and "%" not in t)
    return targets


def make_targets_named(texts: dict[str, str]) -> dict[str, set[str]]:
    """target -> the pages that name it: ``make [VAR=value ...] TARGET`` in code (one
    target per command, as the docs write them; what follows it is prose or variables)."""
    named: dict[str, set[str]] = {}
    for page, text in texts.items():
        for fragment in code_fragments(text):
            for m in re.finditer(r"(?:^|[\s(])make\s+(.*)", fragment):
                for token in m.group(1).split():
                    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", token):
                        continue  # a variable: MACHINE=..., SWEEP_ARGS=...
                    if re.fullmatch(r"[a-z][a-z0-9_-]*", token):
                        named.setdefault(token, set()).add(page)
                    break
    return named


def missing_make_targets(texts: dict[str, str], targets: set[str]) -> dict[str, set[str]]:
    return {t: p for t, p in make_targets_named(texts).items() if t not in targets}


# ---------------------------------------------------------------- command lines
SPHBENCH = re.compile(r"(?:^|[\s(/])(?:sphbench|python3? -m sph_core(?:\.cli)?)\s+([a-z][\w-]*)")
MODULE = re.compile(r"(?:^|[\s(/])python3? -m ((?:sph_core|analysis)(?:\.\w+)+)")
ANY_COMMAND = re.compile(r"(?:^|[\s(/])(?:sphbench\s|python3? -m\s|make\s)")


class _Captured(Exception):
    def __init__(self, parser):
        self.parser = parser


def module_parser(module: str) -> argparse.ArgumentParser:
    """The argparse parser of ``python -m MODULE``: its ``main([])`` is run up to its
    ``parse_args`` (no process, no work)."""
    mod = importlib.import_module(module)
    if not hasattr(mod, "main"):
        raise LookupError(f"{module} has no main()")
    original = argparse.ArgumentParser.parse_args

    def capture(self, *args, **kwargs):
        raise _Captured(self)

    argparse.ArgumentParser.parse_args = capture
    try:
        mod.main([])
    except _Captured as c:
        return c.parser
    finally:
        argparse.ArgumentParser.parse_args = original
    raise LookupError(f"{module}.main() parses no arguments with argparse")


def parser_options(parser: argparse.ArgumentParser) -> set[str]:
    """The option strings a parser accepts, its subcommands' included."""
    out = set(parser._option_string_actions)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= parser_options(sub)
    return out


def sphbench_options() -> dict[str, set[str]]:
    """Subcommand -> the option strings its parser accepts (sph_core.cli.build_parser)."""
    from sph_core.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {name: set(p._option_string_actions) for name, p in sub.choices.items()}


def _options_after(fragment: str, end: int) -> list[str]:
    rest = fragment[end:]
    nxt = ANY_COMMAND.search(rest)
    return OPTION.findall(rest[: nxt.start()] if nxt else rest)


def cli_problems(texts: dict[str, str], sphbench: dict[str, set[str]], module_options=None) -> list[str]:
    """Options the pages give ``sphbench SUB`` (or ``python -m sph_core[.cli] SUB``) that
    SUB does not accept, unknown subcommands, options given ``python -m MODULE`` that
    MODULE's parser does not accept, and bare options (a span starting with --) on a page
    of :data:`BARE_OPTIONS_OF` that its command line does not accept."""
    module_options = module_options or (lambda m: parser_options(module_parser(m)))
    cache: dict[str, set[str]] = {}

    def accepted(module):
        if module not in cache:
            cache[module] = module_options(module)
        return cache[module]

    every = set().union(*sphbench.values())
    problems = []
    for page, text in texts.items():
        for fragment in code_fragments(text):
            for m in SPHBENCH.finditer(fragment):
                sub = m.group(1)
                if sub not in sphbench:
                    problems.append(f"{page}: `{fragment}`: no subcommand {sub!r}")
                    continue
                problems += [
                    f"{page}: `{fragment}`: sphbench {sub} has no option {o}"
                    for o in _options_after(fragment, m.end())
                    if o not in sphbench[sub]
                ]
            for m in MODULE.finditer(fragment):
                module = m.group(1)
                if module == "sph_core.cli":
                    continue
                options = _options_after(fragment, m.end())
                if options:
                    try:
                        ok = accepted(module)
                    except (ImportError, LookupError) as exc:
                        problems.append(f"{page}: `{fragment}`: {exc}")
                        continue
                    problems += [
                        f"{page}: `{fragment}`: python -m {module} has no option {o}" for o in options if o not in ok
                    ]
        owner = BARE_OPTIONS_OF.get(Path(page).name)
        if owner is None:
            continue
        for span in inline_spans(text):
            if not span.startswith("--"):
                continue
            ok = every if owner == "sphbench" else accepted(owner)
            problems += [f"{page}: `{span}`: {owner} has no option {o}" for o in OPTION.findall(span) if o not in ok]
    return problems


# ---------------------------------------------------------------- links
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def heading_anchors(text: str) -> set[str]:
    """GitHub's anchors of a page's headings (lower case, punctuation dropped, spaces
    to hyphens, -1, -2, ... on repeats)."""
    _, prose = split_markdown(text)
    seen: dict[str, int] = {}
    out = set()
    for line in prose.splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def link_problems(texts: dict[str, str], root: Path) -> list[str]:
    """Relative links (and images) that leave the repository or reach no file, and
    anchors that name no heading of their page."""
    problems = []
    root = root.resolve()
    for page, text in texts.items():
        _, prose = split_markdown(text)
        prose = SPAN.sub("", prose)
        for target in LINK.findall(prose):
            if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):
                continue  # https:, mailto:, ...
            path, _, anchor = target.partition("#")
            if not path:  # an anchor on the page itself
                rel, other = page, text
            else:
                dest = ((root / page).parent / path).resolve()
                if root != dest and root not in dest.parents:
                    problems.append(f"{page}: link {target!r} leaves the repository")
                    continue
                if not dest.exists():
                    problems.append(f"{page}: link {target!r}: no such file")
                    continue
                rel = dest.relative_to(root).as_posix()
                other = texts.get(rel) or dest.read_text(encoding="utf-8") if dest.suffix == ".md" else None
            if anchor and other is not None and anchor not in heading_anchors(other):
                problems.append(f"{page}: link {target!r}: no heading #{anchor} in {rel}")
    return problems


def length_problems(texts: dict[str, str], limit: int = MAX_README_LINES) -> list[str]:
    lines = len(texts["README.md"].splitlines())
    return [f"README.md has {lines} lines (at most {limit})"] if lines > limit else []


def section(text: str, title: str) -> str:
    """The body of the ``## title`` section of a page ("" if it has none)."""
    m = re.search(rf"^## {re.escape(title)}\s*$(.*?)(?=^## |\Z)", text, re.M | re.S)
    return m.group(1) if m else ""


def unreported_figures(readme: str, report: str) -> list[str]:
    """Figures (numbers with two decimals) that the README's question and answer quote
    and the committed report (reports/README.md) does not hold."""
    quoted = section(readme, "The question") + section(readme, "The answer so far")
    return [
        f
        for f in re.findall(r"(?<![\d.])\d+\.\d{2}(?![\d.])", quoted)
        if not re.search(rf"(?<![\d.]){re.escape(f)}(?!\d)", report)
    ]


def outside_folder_problems(texts: dict[str, str]) -> list[str]:
    """Mentions of a folder beside the repository (``../shared``): users do not have it."""
    return [
        f"{page}: line {i}: {line.strip()}"
        for page, text in texts.items()
        for i, line in enumerate(text.splitlines(), 1)
        if re.search(r"\.\./+shared\b", line)
    ]


# ================================================================= the checks
@pytest.fixture(scope="module")
def texts():
    return pages()


@pytest.fixture(scope="module")
def targets():
    return makefile_targets(MAKEFILE.read_text(encoding="utf-8"))


def test_the_docs_exist_and_the_readme_links_each(texts):
    docs = [p for p in texts if p.startswith("docs/")]
    assert len(docs) >= 9, docs
    readme_links = set(LINK.findall(SPAN.sub("", split_markdown(texts["README.md"])[1])))
    assert not [d for d in docs if d not in readme_links], "docs the README does not link"


def test_readme_is_short(texts):
    assert not length_problems(texts)


def test_every_make_target_named_exists_in_the_makefile(texts, targets):
    missing = {t: p for t, p in missing_make_targets(texts, targets).items() if t not in PENDING_TARGETS}
    assert not missing, f"make targets named but not in the Makefile: {missing}"


@pytest.mark.parametrize("target", PENDING_TARGETS)
def test_the_development_targets_exist_in_the_makefile(texts, targets, target):
    assert target in make_targets_named(texts), f"the README no longer names make {target}"
    if target not in targets:
        pytest.xfail(f"make {target} is named in the README but not in the Makefile yet")


def test_every_option_named_is_accepted_by_its_command_line(texts):
    problems = cli_problems(texts, sphbench_options())
    assert not problems, "\n".join(problems)


def test_every_relative_link_reaches_a_file_of_the_repository(texts):
    problems = link_problems(texts, ROOT)
    assert not problems, "\n".join(problems)


def test_the_readme_quotes_only_figures_of_the_committed_report(texts):
    readme = texts["README.md"]
    assert section(readme, "The answer so far"), "the README has no answer section"
    report = (ROOT / "reports" / "README.md").read_text(encoding="utf-8")
    missing = unreported_figures(readme, report)
    assert not missing, f"figures quoted in the README but not in reports/README.md: {missing}"


def test_nothing_refers_to_a_folder_outside_the_repository(texts):
    problems = outside_folder_problems(texts)
    assert not problems, "\n".join(problems)


# ================================================================= the checks can fail
def test_makefile_parser_finds_rules_not_variables():
    text = "VAR := a: b\nX ?= 1\n.PHONY: a b\n$(STAMP): x\na: b\nb c: ; @true\n\tnot: a-rule\nd:: e\nf: VAR = 2\n"
    assert makefile_targets(text) == {"a", "b", "c", "d", "f"}


def test_a_make_target_that_does_not_exist_is_found():
    texts = {"x.md": "Run `make bench-quick MACHINE=m` and `make help lists`\n\n```\nmake frobnicate  # no\n```\n"}
    assert missing_make_targets(texts, {"bench-quick", "help"}) == {"frobnicate": {"x.md"}}
    assert missing_make_targets(texts, {"bench-quick", "help", "frobnicate"}) == {}


def test_an_option_a_command_line_does_not_accept_is_found():
    sphbench = {"run": {"--driver", "--out", "-h", "--help"}, "models": {"--json"}}
    modules = {"sph_core.study.sweep": {"--out", "--serial"}}.__getitem__
    good = {
        "cli.md": "`sphbench run --driver NAME --out F` and `python -m sph_core models --json`\n"
        "`python -m sph_core.study.sweep stability --serial --out D`, `--driver`"
    }
    assert cli_problems(good, sphbench, modules) == []
    bad = {
        "cli.md": "`sphbench run --drvier NAME`, `python -m sph_core.cli frobnicate`, "
        "`python -m sph_core.study.sweep stability --quick`, `--json`\n"
        "```\nsphbench models --json --compact | jq .\n```\n"
    }
    problems = cli_problems(bad, sphbench, modules)
    assert len(problems) == 4, problems
    for needle in ("--drvier", "'frobnicate'", "--quick", "--compact"):
        assert any(needle in p for p in problems), (needle, problems)
    bare = {"cli.md": "`--no-such-option`"}
    assert cli_problems(bare, sphbench, modules)


def test_the_real_parsers_are_read():
    options = sphbench_options()
    assert {"run", "bench", "drivers", "models", "info"} <= set(options)
    assert "--driver" in options["run"] and "--driver" not in options["models"]
    assert "--scheduler" in module_parser("sph_core.study.sweep")._option_string_actions
    # a module with subcommands: their options count, an unknown one is still found
    assert {"--out", "--html-dir", "--port", "--record"} <= parser_options(module_parser("analysis.dashboard"))
    bad = {"protocol.md": "`python -m analysis.dashboard screenshot --outt x.png`"}
    (problem,) = cli_problems(bad, options)
    assert problem.endswith("python -m analysis.dashboard has no option --outt")


def test_a_broken_link_or_anchor_is_found(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# Title\n\n## The study: `make sweep`\n")
    good = {
        "README.md": "[a](docs/a.md) [b](docs/a.md#the-study-make-sweep) [c](#top) "
        "[w](https://example.org/x.md) `[not](a-link.md)`\n\n# Top\n"
    }
    assert link_problems(good, tmp_path) == []
    bad = {"README.md": "[a](docs/b.md) [b](docs/a.md#nowhere) [c](../shared/x.md) [d](#gone)\n"}
    problems = link_problems(bad, tmp_path)
    assert len(problems) == 4, problems
    assert outside_folder_problems({"x.md": "see ../shared/data"})


def test_a_long_readme_is_found():
    assert length_problems({"README.md": "line\n" * MAX_README_LINES}) == []
    assert length_problems({"README.md": "line\n" * (MAX_README_LINES + 1)})


def test_a_figure_the_report_does_not_hold_is_found():
    readme = "## The question\n16.55x\n\n## The answer so far\n32.20 ms, 3.2 s\n\n## Two commands\nPython 3.10-3.12\n"
    assert unreported_figures(readme, "| 16.55 | 32.20 [1.00, 2.00] |") == []
    assert unreported_figures(readme, "| 16.55 | 132.20 |") == ["32.20"]
