# Two entry points for a fresh machine with Python 3.11: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint clean

$(STAMP): requirements.txt requirements-test.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt -r requirements-test.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/tirefriction demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy tirefriction_ros/interfaces.py tirefriction_ros/core tirefriction_ros/bagio
	$(BIN)/python -m pytest -q --doctest-modules test tirefriction_ros

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy tirefriction_ros/interfaces.py tirefriction_ros/core tirefriction_ros/bagio

clean:
	rm -rf $(VENV) build install log out .pytest_cache .ruff_cache .mypy_cache
