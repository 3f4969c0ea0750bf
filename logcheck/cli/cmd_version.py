"""``logcheck version``: the versions of logcheck and the libraries it uses."""

from __future__ import annotations

import typer

from .app import app, print_json, with_schema


@app.command("version")
def version_cmd(json_out: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Print logcheck's version and those of its dependencies."""
    from logcheck._versions import versions

    v = versions()
    if json_out:
        print_json(with_schema("version", v))
    else:
        for k, val in v.items():
            print(f"{k:12s} {val}")
