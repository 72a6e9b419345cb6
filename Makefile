# The two commands a newcomer needs (see README):
#   make demo   sets everything up and runs the main job
#   make test   sets everything up, then runs the linter, the format check, the type check and
#               the whole test suite
# and while working: `make test-fast` (the suite less the tests marked slow) and `make format`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Headless rendering: pygame draws into an off-screen surface.
export SDL_VIDEODRIVER ?= dummy

.PHONY: setup demo test test-fast lint format typecheck mutation figures docs

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[train,render,dev,distributed,docs]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m training.demo

# The tools' versions are pinned in pyproject.toml's dev extra, so that a new release cannot
# change what passes.
test: lint typecheck
	$(BIN)/python -m pytest -q -n 2

# The suite less the tests marked slow (training, dense grids, CLI runs): a few minutes, for
# the loop of work; `make test` is the check.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# Rewrites the sources in place: the format, then the lint fixes ruff can make itself.
format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# mypy on the packages a user imports; what it checks is set in pyproject.toml's [tool.mypy].
typecheck: $(STAMP)
	$(BIN)/mypy

# Every figure in docs/, each by the command its README caption names; trains a 300k-step evader
# for the last two (minutes on two cores), or draws EVADER_RUN=runs/<run> if given.
figures: $(STAMP)
	$(BIN)/python -m training.figures --out docs $(if $(EVADER_RUN),--evader-run $(EVADER_RUN))

# Slow (each mutant runs real tests), so not part of `make test`; see tools/mutation.py.
mutation: $(STAMP)
	$(BIN)/python tools/mutation.py --json reports/mutation.json

# The documentation site (mkdocs.yml) into site/, strictly: a broken link or a page missing from
# the navigation fails. `make test` builds it too (tests/test_docs.py), beside running every page's
# code blocks.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
