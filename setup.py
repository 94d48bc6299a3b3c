"""The one build step pyproject.toml cannot state: the tour page ships in the wheel as ``server/web/``.

``web/`` at the repository root stays the source of the page (beside ``server/``, as the web layer is beside
the service); package data cannot name files outside a package, so ``build_py`` copies them in.
``server.settings.DEFAULT_WEB_DIR`` reads the packaged copy when there is one, else the checkout's ``web/``.
"""

from __future__ import annotations

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

WEB = Path(__file__).resolve().parent / "web"


class BuildWithWeb(build_py):
    """``build_py``, then ``web/*`` (plain files) into ``server/web/`` of the build."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the checkout's web/ itself
        target = Path(self.build_lib) / "server" / "web"
        self.mkpath(str(target))
        for f in sorted(WEB.iterdir()):
            if f.is_file() and not f.name.startswith("."):
                self.copy_file(str(f), str(target / f.name))


setup(cmdclass={"build_py": BuildWithWeb})
