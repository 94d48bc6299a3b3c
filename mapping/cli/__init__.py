"""The ``semmap`` command line (console script ``mapping.cli:main``): a thin typer layer over the library.

Each command lives in its own module here and exposes ``register(app)``; modules are
discovered by name so that a new command needs no edit to this file. The web service's
commands (``serve``, ``demo``, in :mod:`mapping.cli.serve`) import the server only when run.
"""

from __future__ import annotations

import importlib
import pkgutil

import typer

app = typer.Typer(
    name="semmap",
    help="Semantic maps from narrated guided tours, and semantic communities of city drives.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Semantic maps from narrated guided tours, and semantic communities of city drives."""


def _register_all() -> None:
    for mod in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{mod.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


_register_all()


def main() -> None:
    """Run the ``semmap`` command line on ``sys.argv``."""
    app()
