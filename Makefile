# Two commands for a fresh clone: `make demo` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
DEPS := $(VENV)/.deps-installed
BUILT := install/.built
SOURCES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc')

.PHONY: all build demo test clean

all: build

$(DEPS): requirements.txt
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip==25.3
	$(VENV)/bin/pip install --quiet -r requirements.txt
	touch $@

$(BUILT): $(DEPS) $(SOURCES) scripts/build.sh
	scripts/build.sh
	touch $@

build: $(BUILT)

demo: build
	scripts/env.sh rtht demo --out runs/demo

test: build
	scripts/env.sh python -m pytest $(PYTEST_ARGS)

clean:
	rm -rf build install log runs
