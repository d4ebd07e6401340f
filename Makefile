# Two commands for a fresh clone (see README):
#   make demo   sets up .venv and runs the node on the bundled arm scene
#   make test   sets up .venv and runs the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: setup demo test bench clean

setup: $(STAMP)

$(STAMP): requirements.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

demo: setup
	$(BIN)/muscle-ros demo

test: setup
	$(BIN)/python -m pytest -q test

bench: setup
	$(BIN)/muscle-ros bench

clean:
	rm -rf $(VENV) build *.egg-info
