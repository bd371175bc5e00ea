# make serve: create .venv, install, start the console on the simulated sensor
# make test:  create .venv, install with the tests' extras, run every test (the backend's
#             on SQLite and on PostgreSQL)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP_RUN := $(VENV)/.installed-run
STAMP_DEV := $(VENV)/.installed-dev
# the tests' extras: dev tools, pylon (its camera emulation runs the camera tests), dask,
# psycopg (the PostgreSQL pass), roboticstoolbox (the KUKA and ABB program checks)
TEST_EXTRAS ?= dev,basler,batch,postgres,robots
# pytest-xdist workers of each pass (a test module per worker; 2 cores here and in CI)
TEST_WORKERS ?= 2
PYTEST := $(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile

.PHONY: serve test lint bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

$(STAMP_RUN): pyproject.toml | $(PY)
	$(PY) -m pip install -e .
	touch $@

$(STAMP_DEV): pyproject.toml | $(PY)
	$(PY) -m pip install -e '.[$(TEST_EXTRAS)]'
	touch $@ $(STAMP_RUN)

# make serve STAGE=sim-plc: the simulated PLC beside it, the stage over OPC UA
serve: $(STAMP_RUN)
	$(VENV)/bin/seamteach serve $(if $(STAGE),--stage $(STAGE),)

# every test on SQLite, then the backend's again on a real PostgreSQL server that the tests
# start (Debian's postgresql: tests/pg.py); either pass failing (pytest's exit 5, no test
# collected, included) fails the target
test: $(STAMP_DEV)
	$(PYTEST); rc=$$?; \
	echo "== the backend tests again, on PostgreSQL =="; \
	SEAMTEACH_TEST_DATABASE=postgresql $(PYTEST) tests/backend \
		-m "not sqlite_only and not database_free"; pg=$$?; \
	[ $$rc -eq 0 ] && [ $$pg -eq 0 ]

# style, the import contracts of the design card (pyproject.toml), the type check
lint: $(STAMP_DEV)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

bench: $(STAMP_DEV)
	$(PY) bench/sim.py
	$(PY) bench/vision.py
	$(PY) bench/accuracy.py
	$(PY) bench/readme_accuracy.py
	$(PY) bench/teach.py
	$(PY) bench/api_load.py
	$(PY) bench/console.py
	$(PY) bench/export.py
	$(PY) bench/api_heavy.py
	$(PY) bench/heavy_session.py
	$(PY) bench/heavy_limits.py
	$(PY) bench/first_run.py
	$(PY) bench/screenshot.py
	$(PY) bench/soak.py
	$(PY) bench/memory.py
	$(PY) bench/camera.py
	$(PY) bench/batch.py
	$(PY) bench/start.py
	$(PY) bench/calibrate.py
	$(PY) bench/robot_check.py
	$(PY) bench/inspection.py
	$(PY) bench/guided_calibration.py
	$(PY) bench/throughput.py
	$(PY) bench/fast_teaching.py
	$(PY) bench/plc.py
	$(PY) bench/render_pages.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
