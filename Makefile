# Calibration station. `make demo` and `make test` set up everything they need.
#
# The environment is the lock's: uv.lock holds exact, hashed versions of every package for
# Python 3.11-3.13, and `uv sync --frozen` installs exactly those, whatever the index serves
# today. `make lock` refreshes it (README "Dependencies"); `make test-latest` runs the suite
# on the newest releases pyproject.toml allows, in a throw-away venv.
VENV    ?= .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed-stamp
UV_DIR  := .uv
UV      := $(UV_DIR)/bin/uv
PYTHON  ?= python3
# uv uses the machine's Python (never downloads one) and installs into $(VENV).
UV_ENV  := UV_PYTHON_DOWNLOADS=never UV_PROJECT_ENVIRONMENT=$(VENV)

.PHONY: demo test test-unit test-latest bench lint lock system-deps clean

# One line while it works and the time it took; the tools' own output goes to
# $(INSTALL_LOG), shown only if the install fails.
INSTALL_LOG := $(VENV).install.log
$(UV): tools/uv.txt
	@$(PYTHON) -m pip install -q --disable-pip-version-check --no-warn-script-location \
	  --upgrade --target $(UV_DIR) --require-hashes -r tools/uv.txt > $(INSTALL_LOG) 2>&1 \
	  || { echo "installing uv FAILED (last lines of $(INSTALL_LOG) below)"; \
	       tail -n 25 $(INSTALL_LOG) >&2; exit 1; }
	@touch $(UV)

# --compile-bytecode and compileall: the packages' .pyc files are written once here. A machine
# with PYTHONDONTWRITEBYTECODE set (the development machine's is; README "Dependencies" has the
# figures) otherwise compiles numpy, scipy, matplotlib and textual from source in every process.
$(STAMP): pyproject.toml uv.lock $(UV)
	@printf 'setting up %s from uv.lock ... ' '$(VENV)'; start=$$(date +%s%N); \
	if { $(UV_ENV) $(UV) sync --frozen --compile-bytecode --extra test --python $(PYTHON) && \
	     $(PY) -m compileall -q station drivers; \
	   } > $(INSTALL_LOG) 2>&1; then \
	  touch $(STAMP); rm -f $(INSTALL_LOG); \
	  tenths=$$(( ($$(date +%s%N) - start) / 100000000 )); \
	  echo "done in $$((tenths / 10)).$$((tenths % 10)) s"; \
	else \
	  echo "FAILED (last lines of $(INSTALL_LOG) below)"; tail -n 25 $(INSTALL_LOG) >&2; exit 1; \
	fi

# Refresh uv.lock to the newest releases pyproject.toml allows (then `make test`, commit).
lock: $(UV)
	$(UV_ENV) $(UV) lock --upgrade --python $(PYTHON)

# The whole suite on the newest releases pyproject.toml allows, ignoring the lock: what
# next month's install would get. The venv is thrown away afterwards.
LATEST_VENV := $(CURDIR)/.venv-latest
test-latest: $(UV) system-deps
	@rm -rf $(LATEST_VENV)
	@UV_PYTHON_DOWNLOADS=never $(UV) venv -q --python $(PYTHON) $(LATEST_VENV)
	@UV_PYTHON_DOWNLOADS=never $(UV) pip install -q --python $(LATEST_VENV)/bin/python \
	  --upgrade --compile-bytecode --no-sources -e '.[test]'
	@echo "newest releases allowed:"; $(UV) pip list --python $(LATEST_VENV)/bin/python \
	  | grep -iE '^(numpy|scipy|filterpy|h5py|pymodbus|pyserial|httpx|protobuf|textual|matplotlib|cryptography|jsonschema|psycopg|pytest|ruff) '
	@status=0; $(LATEST_VENV)/bin/ruff check station drivers tests bench && \
	  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(LATEST_VENV)/bin/python -m pytest -q -n auto -p no:cacheprovider || status=$$?; \
	  rm -rf $(LATEST_VENV); exit $$status

# Debian tools the system tests use: pdftotext (certificate), tmux (TUI at fixed sizes), socat,
# mbpoll and curl (tests/system/conformance: third-party Modbus and HTTP clients), and the
# PostgreSQL server (registry tests start a throw-away cluster with its initdb).
system-deps:
	@missing=""; for t in pdftotext:poppler-utils tmux:tmux socat:socat mbpoll:mbpoll curl:curl; do \
	  command -v $${t%%:*} >/dev/null 2>&1 || missing="$$missing $${t##*:}"; done; \
	command -v initdb >/dev/null 2>&1 || ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 \
	  || missing="$$missing postgresql"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else echo "warning: missing$$missing (install with apt-get); tests that need them are skipped"; fi; fi

demo: $(STAMP)
	@$(VENV)/bin/station tui --sim

# One BLAS thread for the suite's workers (and every process they start): the station's
# matrices are small, two workers share two cores, and a thread pool each made the suite
# slower; every process of one run computes alike (a certificate and its verification).
test: $(STAMP) system-deps
	$(VENV)/bin/ruff check station drivers tests bench
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(PY) -m pytest -q -n auto

test-unit: $(STAMP)
	$(PY) -m pytest -q -n auto tests/unit

bench: $(STAMP)
	$(PY) -m bench

lint: $(STAMP)
	$(VENV)/bin/ruff check station drivers tests bench

clean:
	rm -rf $(VENV) $(UV_DIR) .venv-latest build *.egg-info .pytest_cache .ruff_cache
