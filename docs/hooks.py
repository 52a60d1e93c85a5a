"""mkdocs hooks: the pages generated at build time (never committed, so never stale).

- `cli.md`: the command-line reference, every subcommand's `--help` from jaxdem's own parser;
- `notebooks/*.ipynb`: the repository's notebooks, handed to mkdocs-jupyter (this hook runs
  before it) to be rendered as pages.
"""

from __future__ import annotations

import pathlib

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _cli_reference() -> str:
    import os

    from jaxdem.cli._main import build_parser

    os.environ["COLUMNS"] = "100"  # argparse wraps help to the terminal: one width for the site
    parser = build_parser()
    parser.prog = "jaxdem"
    lines = [
        "# Command-line reference",
        "",
        "Generated from `jaxdem --help` and each subcommand's `--help` when the site is built.",
        'Numeric flags take SI numbers or quantities with units (`--v0 "2 m/min"`); bad input',
        "is refused with one line on stderr and exit status 2.",
        "",
        "```text",
        parser.format_help().rstrip(),
        "```",
    ]
    actions = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    for name, sub in actions[0].choices.items():
        sub.prog = f"jaxdem {name}"
        lines += ["", f"## jaxdem {name}", "", "```text", sub.format_help().rstrip(), "```"]
    return "\n".join(lines) + "\n"


@event_priority(100)  # before mkdocs-jupyter's on_files, which turns notebooks into pages
def on_files(files: Files, config) -> Files:
    files.append(File.generated(config, "cli.md", content=_cli_reference()))
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        files.append(
            File(
                f"notebooks/{path.name}",
                src_dir=str(ROOT),
                dest_dir=config["site_dir"],
                use_directory_urls=config["use_directory_urls"],
            )
        )
    return files
