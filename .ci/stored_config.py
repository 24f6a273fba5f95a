"""Write the book's configuration for a build from the stored outputs (``make stored-book``).

``_config.yml`` builds the book from the MyST sources and executes every chapter.  This variant
executes nothing: it reads the paired ``.ipynb`` files, with the outputs that ``make notebooks``
stored and that nbval (``make test``) has just checked by executing the chapters again.  So CI
executes each chapter once instead of twice.

Usage: ``python .ci/stored_config.py _config.yml > _config_stored.yml``
"""

import sys
from pathlib import Path

import yaml


def paired_sources(root: Path) -> list[str]:
    """The MyST sources that have a paired notebook, relative to the book's root."""
    return sorted(str(md.relative_to(root)) for md in root.glob("book/*.md") if md.with_suffix(".ipynb").exists())


def stored_config(config: dict, root: Path) -> dict:
    """``config`` with execution off, the notebooks included and their MyST sources excluded."""
    stored = dict(config)
    stored["execute"] = {**config["execute"], "execute_notebooks": "off"}
    excluded = [p for p in config["exclude_patterns"] if p != "**.ipynb"]
    stored["exclude_patterns"] = excluded + paired_sources(root)
    return stored


if __name__ == "__main__":
    path = Path(sys.argv[1])
    yaml.safe_dump(stored_config(yaml.safe_load(path.read_text()), path.parent), sys.stdout, sort_keys=False)
