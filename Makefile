# Two entry points for a fresh machine with Python 3.11 and pip: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint docs urdf browser screenshots clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test,docs]'
	touch $(STAMP)

# the demo needs the runtime package only (no test or docs tools), installed quietly, one line per step
DEMO_STAMP := $(VENV)/.demo-installed
PIP_QUIET := --quiet --disable-pip-version-check --no-warn-script-location

$(DEMO_STAMP): pyproject.toml
	@echo "demo: installing robot-placement into $(VENV) (the runtime only; a few minutes the first time)"
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@$(BIN)/python -m pip install $(PIP_QUIET) --upgrade pip
	@$(BIN)/python -m pip install $(PIP_QUIET) -e .
	@touch $(DEMO_STAMP)

demo: $(DEMO_STAMP)
	@echo "demo: the paper's examples beside ours (robot-placement reproduce)"
	@$(BIN)/robot-placement reproduce
	@echo "demo: the S-800 report (robot-placement report robot_placement/tasks/s800_paper.yaml)"
	@$(BIN)/robot-placement report robot_placement/tasks/s800_paper.yaml --out out/s800_paper
	@echo "demo: the planar arm's report (robot-placement report robot_placement/tasks/planar2_paper.yaml)"
	@$(BIN)/robot-placement report robot_placement/tasks/planar2_paper.yaml --out out/planar2_paper
	@echo "open out/s800_paper/index.html and out/planar2_paper/index.html in a browser"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# the tests on every core (pytest-xdist): the suite is CPU-bound and its tests are independent
test: lint
	$(BIN)/python -m pytest -n auto

# The documentation site (mkdocs.yml), built strictly into site/; tests/test_docs.py builds it in `make test`
# the site with the notebooks executed (their outputs are stripped in git); the tests build it without
docs: $(STAMP)
	DOCS_EXECUTE_NOTEBOOKS=true NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	@echo "open $(CURDIR)/site/index.html"

# Debian's Chromium, for the headless-browser test of the meshcat view (root; optional)
browser:
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

# docs/images/view.png and map.png for the README (needs chromium, see `browser`)
screenshots: $(STAMP)
	$(BIN)/python scripts/make_screenshots.py

urdf: $(STAMP)
	$(BIN)/python scripts/generate_urdf.py

clean:
	rm -rf $(VENV) build dist site docs/generated .pytest_cache .ruff_cache
