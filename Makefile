# r3book: `make book` builds the HTML book, `make test` runs all tests.
# Both set up the virtual environment .venv/ from environment.txt first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The executed pages: the chapters and the appendix, then the intro (it reads the values the chapters stored).
# book/problem.md and book/bibliography.md are plain pages.
CHAPTERS := $(sort $(wildcard book/[0-9]*.md)) book/appendix_benchmark.md book/intro.md

MATHJAX_VERSION := 3.2.2
MATHJAX := _mathjax/mathjax/tex-chtml.js

.PHONY: venv book stored-book test unit notebooks readme benchmark clean browser-test chromium

venv: $(STAMP)

$(STAMP): environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

# Execute every chapter (never from a cache) and build _build/html; fail on any error or warning.
book: venv $(MATHJAX)
	$(BIN)/jupyter-book build . -W -n --keep-going

# The same book from the outputs stored in the paired .ipynb files, executing nothing: for CI, after
# `make test`, whose nbval run has just executed every chapter and compared its outputs with these.
stored-book: venv $(MATHJAX)
	$(BIN)/python .ci/stored_config.py _config.yml > _config_stored.yml
	$(BIN)/jupyter-book build . --config _config_stored.yml -W -n --keep-going

# A local MathJax (npm registry), so that the formulas render without internet access.
$(MATHJAX):
	rm -rf .mathjax _mathjax
	npm install --silent --no-save --no-audit --no-fund --prefix .mathjax mathjax@$(MATHJAX_VERSION)
	mkdir -p _mathjax
	cp -r .mathjax/node_modules/mathjax/es5 _mathjax/mathjax

# Build the book (BOOK=stored-book: from the stored outputs), then load every page in headless
# chromium and check formulas, images, animation.
BOOK ?= book
browser-test: $(BOOK) chromium
	$(BIN)/python tests/browser_check.py _build/html --chromium $(CHROMIUM)

# Debian's chromium, installed where missing (needs root, as in CI).
CHROMIUM ?= chromium
chromium:
	@command -v $(CHROMIUM) >/dev/null || { apt-get update && apt-get install -y --no-install-recommends chromium; }

# Unit tests of r3lib and nbval on every chapter notebook, on two processes (a test file stays on one,
# so that the cells of a notebook run in order in one kernel).  They run with glibc's libm variants
# for CPUs without FMA and AVX2 (GLIBC_TUNABLES; no effect where the CPU has neither): sin, cos and
# exp then round differently in the last bit from the variants `make notebooks` used, as on another
# machine, so an output stored with more digits than the computation determines fails here.
OTHER_ROUNDING := GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2_Usable,-FMA_Usable,-AVX2,-FMA
test: venv
	$(OTHER_ROUNDING) $(BIN)/python -m pytest tests book -n 2 --dist loadfile --nbval --nbval-current-env --nbval-sanitize-with tests/nbval_sanitize.cfg -v

unit: venv
	$(BIN)/python -m pytest tests

# Re-execute the chapters and store their outputs in the paired .ipynb files.
notebooks: venv
	@for md in $(CHAPTERS); do \
	  nb=$${md%.md}.ipynb; \
	  echo "executing $$md"; \
	  $(BIN)/jupytext --to ipynb --execute --output $$nb $$md || exit 1; \
	done

# The README's results table, from the values the chapters stored (tests/test_report.py checks it).
readme: venv
	$(BIN)/python -m r3lib.report readme

benchmark: venv
	@for b in benchmarks/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf _build
