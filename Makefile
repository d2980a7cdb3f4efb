# Set-up and everyday commands. `make run` and `make test` work on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test lint bench plot docs clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# compileall: an editable install leaves the bytecode to the first run, which writes none
# where PYTHONDONTWRITEBYTECODE is set; without it every command compiles the sources again.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[fast]'
	$(BIN)/python -m compileall -q mtimdp_cli
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[test]'
	$(BIN)/python -m compileall -q mtimdp_cli
	touch $@ $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/mtimdp run configs/example1.yaml --out runs/example1
	@echo 'mtimdp is in $(BIN)/: run `source $(BIN)/activate` (or export PATH="$$PWD/$(BIN):$$PATH") to use it'

# The plot extra (matplotlib) into the same editable environment (a plain `pip install
# '.[plot]'` would replace the editable install with a copy).
plot: $(VENV)/.installed
	$(BIN)/pip install -q -e '.[plot]'

lint: $(VENV)/.installed-test
	$(BIN)/ruff check mtimdp_cli tests benchmarks

# pytest exits 5 when it collected nothing: that must fail CI, not pass silently.
# -n auto: pytest-xdist, one worker per core; worksteal evens out the few long tests.
test: lint
	$(BIN)/python -m pytest -n auto --dist worksteal; s=$$?; \
	if [ $$s -eq 5 ]; then echo "pytest collected no tests" >&2; exit 1; fi; exit $$s

bench: $(VENV)/.installed-test
	$(BIN)/python -m benchmarks.run
	$(BIN)/python -m benchmarks.suite

# The user guide (docs/, mkdocs.yml) built into site/; --strict turns every warning (a broken
# link, a page missing from the nav) into a failure.
docs: $(VENV)/.installed
	$(BIN)/pip install -q -e '.[docs]'
	$(BIN)/mkdocs build --strict -d site

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
