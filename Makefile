# Two commands on a fresh machine:  make run   (install + one default episode)
#                                   make test  (install + the test suite)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install run test test-all bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[test]'
	touch $(STAMP)

run: install
	$(BIN)/ducct-run

test: install
	$(BIN)/pytest -q

test-all: install
	$(BIN)/pytest -q -m ''

bench: install
	$(BIN)/ducct-bench

clean:
	rm -rf $(VENV) outputs/2* multirun
