# Calibration station. `make demo` and `make test` set up everything they need.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test test-unit bench lint system-deps clean

# One line while it works and the time it took; pip's own output goes to $(INSTALL_LOG),
# shown only if the install fails.
INSTALL_LOG := $(VENV).install.log
$(STAMP): pyproject.toml
	@printf 'setting up %s (first run only) ... ' '$(VENV)'; start=$$(date +%s); \
	if { python3 -m venv $(VENV) && \
	     $(VENV)/bin/pip install -q --disable-pip-version-check --upgrade pip && \
	     $(VENV)/bin/pip install -q --disable-pip-version-check -e '.[test]' && \
	     $(VENV)/bin/python -m compileall -q station drivers; \
	   } > $(INSTALL_LOG) 2>&1; then \
	  touch $(STAMP); rm -f $(INSTALL_LOG); echo "done in $$(( $$(date +%s) - start )) s"; \
	else \
	  echo "FAILED (last lines of $(INSTALL_LOG) below)"; tail -n 25 $(INSTALL_LOG) >&2; exit 1; \
	fi

# Debian tools the system tests use: pdftotext (certificate), tmux (TUI at fixed sizes), socat,
# and the PostgreSQL server (registry tests start a throw-away cluster with its initdb).
system-deps:
	@missing=""; for t in pdftotext:poppler-utils tmux:tmux socat:socat; do \
	  command -v $${t%%:*} >/dev/null 2>&1 || missing="$$missing $${t##*:}"; done; \
	command -v initdb >/dev/null 2>&1 || ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 \
	  || missing="$$missing postgresql"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else echo "warning: missing$$missing (install with apt-get); tests that need them are skipped"; fi; fi

demo: $(STAMP)
	@$(VENV)/bin/station tui --sim

test: $(STAMP) system-deps
	$(VENV)/bin/ruff check station drivers tests bench
	$(PY) -m pytest -q

test-unit: $(STAMP)
	$(PY) -m pytest -q tests/unit

bench: $(STAMP)
	$(PY) -m bench

lint: $(STAMP)
	$(VENV)/bin/ruff check station drivers tests bench

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
