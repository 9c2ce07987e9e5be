# avlib: two commands on a fresh machine with Python 3.11 —
#   make reproduce   build .venv from environment.lock, then run the whole pipeline (avlib reproduce: DVC stages,
#                    training trials one per core; PROFILE=quick for every table and figure on a small budget)
#   make test        build .venv from environment.lock, then run the test suite
# Also: make lab (JupyterLab on the notebooks), make lock (regenerate environment.lock), make vista (real VISTA extra),
#       make ray (Ray extra for avlib sweep --backend ray).

PYTHON ?= python3.11
VENV   := .venv
BIN    := $(CURDIR)/$(VENV)/bin
STAMP  := $(VENV)/.avlib-installed
export PATH := $(BIN):$(PATH)
export PYTHONHASHSEED := 0

.PHONY: reproduce paper test lab lock vista ray lint clean-venv

# (Re)install when the lock or the package metadata is newer than the last install.
$(STAMP): environment.lock pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade "pip>=24"
	$(BIN)/python -m pip install --quiet -r environment.lock
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $(STAMP)

# PROFILE=quick|smoke runs that profile in build/profile-<name>/; JOBS=N trials at once (default: one per core);
# RESTART='STAGE...' trains those stages from the start (the only way a committed run is replaced); YES=1 also
# trains the stages estimated to take longer than a day of this machine.
reproduce: $(STAMP)
	avlib reproduce $(if $(PROFILE),--profile $(PROFILE)) $(if $(JOBS),--jobs $(JOBS)) $(if $(RESTART),--restart $(RESTART)) $(if $(YES),--yes)

# Train nothing: rebuild data/analysis and paper/ from the runs in data/runs (the committed ones on a fresh clone).
paper: $(STAMP)
	avlib reproduce --no-training

test: $(STAMP)
	pytest

# Jupyter's defaults stay: localhost only, with a token. As root (most containers) Jupyter refuses to start
# unless told that root is meant, so it is told exactly when the user is root.
lab: $(STAMP)
	jupyter lab notebooks/ $(if $(filter 0,$(shell id -u)),--allow-root)

lint: $(STAMP)
	ruff check .

# Regenerate environment.lock from pyproject.toml: resolve every dependency (with the dev and bench extras)
# in a throw-away venv and pin what got installed, transitive packages included.
lock:
	rm -rf build/lock-venv
	$(PYTHON) -m venv build/lock-venv
	build/lock-venv/bin/python -m pip install --quiet --upgrade "pip>=24"
	build/lock-venv/bin/python -m pip install --quiet ".[dev,bench]"
	build/lock-venv/bin/python -m pip freeze --all --exclude-editable | grep -v -i '^avlib[= @]' > environment.lock
	rm -rf build/lock-venv

# The optional real-VISTA extra (system packages for headless EGL + the pinned pip extra).
vista: $(STAMP)
	bash scripts/install_vista.sh

# The optional Ray extra (avlib sweep --backend ray): the pinned packages of environment-ray.lock.
ray: $(STAMP)
	$(BIN)/python -m pip install --quiet -c environment.lock -r environment-ray.lock

clean-venv:
	rm -rf $(VENV)
