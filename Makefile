# PBR Lecture. `make serve` and `make test` set everything up on a fresh Debian machine.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
CLASSROOM_HOST ?= 0.0.0.0
CLUSTER_DIR ?= build/cluster
# the exercise's editor: CodeMirror's modules bundled into one ES module (bundles/codemirror.js), served as /vendor/codemirror
EDITOR_BUNDLE := node_modules/.bundles/codemirror/codemirror.js

# Debian packages the project needs: Mesa's EGL/GL (headless rendering) and chromium (tests).
SYSTEM_LIBS := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libglib2.0-0 libxrender1 libxext6 libx11-6 libgomp1
SYSTEM_TEST := chromium fonts-dejavu-core poppler-utils
# several servers on one machine (make cluster and its test): Redis and nginx from Debian
SYSTEM_CLUSTER := redis-server nginx

.PHONY: setup system system-test system-cluster serve classroom cluster dist test bench figures static handout lint clean

setup: system $(VENV)/.installed node_modules/.installed $(EDITOR_BUNDLE)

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

system-cluster:
	$(call ensure_debs,$(SYSTEM_CLUSTER))

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[test]'
	touch $@

node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error
	touch $@

$(EDITOR_BUNDLE): bundles/codemirror.js node_modules/.installed
	npm run --silent bundle

serve: setup
	$(VENV)/bin/pbr-lecture serve --host $(HOST) --port $(PORT)

# the room must reach it: every interface by default (make classroom CLASSROOM_HOST=... PORT=...)
classroom: setup
	$(VENV)/bin/pbr-lecture serve --classroom --host $(CLASSROOM_HOST) --port $(PORT)

# two servers (classroom mode, state in Redis) behind nginx on this machine; configs in build/cluster
cluster: setup system-cluster
	$(PY) -m lecture.serve.cluster --host $(HOST) --port $(PORT) --dir $(CLUSTER_DIR)

# a wheel that brings the front-end assets, slides and shaders: pip install dist/*.whl && pbr-lecture serve
dist: setup
	$(PY) tests/dist.py --out dist

test: setup system-test system-cluster lint
	$(PY) -m pytest -q -rs

bench: setup system-test
	$(PY) -m bench --out build/bench.json

figures: setup
	$(VENV)/bin/pbr-lecture figures --out build/figures

static: setup
	$(VENV)/bin/pbr-lecture static --out build/static

handout: setup system-test
	$(VENV)/bin/pbr-lecture handout --out build/handout.pdf

# ruff (Python: style, imports, line length 120), import-linter (the layers: pyproject.toml), Biome (the page)
lint: setup
	$(VENV)/bin/ruff check lecture tests bench
	$(VENV)/bin/lint-imports --no-cache
	node_modules/.bin/biome lint

clean:
	rm -rf build $(VENV) node_modules
