# PBR Lecture. `make serve` and `make test` set everything up on a fresh Debian machine.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
CLASSROOM_HOST ?= 0.0.0.0

# Debian packages the project needs: Mesa's EGL/GL (headless rendering) and chromium (tests).
SYSTEM_LIBS := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libglib2.0-0 libxrender1 libxext6 libx11-6 libgomp1
SYSTEM_TEST := chromium fonts-dejavu-core

.PHONY: setup system system-test serve classroom test bench figures lint clean

setup: system $(VENV)/.installed node_modules/.installed

# Installs missing Debian packages when run as root; otherwise prints the exact command.
define ensure_debs
	@missing=""; for p in $(1); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then echo "installing:$$missing"; \
	    (apt-get update -qq || true) && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else echo "missing Debian packages:$$missing"; echo "run: sudo apt-get install -y$$missing"; exit 1; fi; \
	fi
endef

system:
	$(call ensure_debs,$(SYSTEM_LIBS))

system-test:
	$(call ensure_debs,$(SYSTEM_TEST))

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[test]'
	touch $@

node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error
	touch $@

serve: setup
	$(VENV)/bin/pbr-lecture serve --host $(HOST) --port $(PORT)

# the room must reach it: every interface by default (make classroom CLASSROOM_HOST=... PORT=...)
classroom: setup
	$(VENV)/bin/pbr-lecture serve --classroom --host $(CLASSROOM_HOST) --port $(PORT)

test: setup system-test
	$(PY) -m pytest -q -rs

bench: setup system-test
	$(PY) -m lecture.bench --out build/bench.json

figures: setup
	$(VENV)/bin/pbr-lecture figures --out build/figures

lint: setup
	$(PY) -m compileall -q lecture tests

clean:
	rm -rf build $(VENV) node_modules
