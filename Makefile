# Two commands for a fresh clone: `make demo` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
DEPS := $(VENV)/.deps-installed
BUILT := install/.built
SOURCES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc')

# The real `ros2` command line for the ros2cli test tier, where the shared sources are at hand
# (a ROS 2 install has it already; elsewhere those tests skip with the reason).
ROS2CLI_SRC := $(wildcard ../shared/ros2cli/install.sh)
ROS2CLI := $(if $(ROS2CLI_SRC),$(VENV)/bin/ros2)

.PHONY: all build demo test bench lint clean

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

$(VENV)/bin/ros2: $(DEPS)
	$(ROS2CLI_SRC) $(VENV)

demo: build
	scripts/env.sh rtht demo --out runs/demo

test: build $(ROS2CLI)
	scripts/env.sh python -m pytest $(PYTEST_ARGS)

bench: build
	scripts/env.sh python bench/realtime.py
	scripts/env.sh python bench/sweep_realtime.py
	scripts/env.sh python bench/separate_rates.py
	scripts/env.sh python bench/executors.py
	scripts/env.sh python bench/core_step.py
	scripts/env.sh python bench/step_cost.py
	scripts/env.sh python bench/run_cost.py
	scripts/env.sh python bench/friction.py
	scripts/env.sh python bench/lossy_link.py
	scripts/env.sh python bench/mdof_step.py
	scripts/env.sh python bench/benchmark_graph.py
	scripts/env.sh python bench/view.py
	scripts/env.sh python bench/discovery.py

CORES := src/rtht_numerical/rtht_numerical/structure.py src/rtht_numerical/rtht_numerical/ground.py src/rtht_numerical/rtht_numerical/mdof.py src/rtht_common/rtht_common/second_order.py src/rtht_common/rtht_common/lockstep.py src/rtht_common/rtht_common/local.py \
	src/rtht_common/rtht_common/params.py src/rtht_common/rtht_common/step.py src/rtht_analysis/rtht_analysis/describing.py src/rtht_common/rtht_common/guard.py \
	src/rtht_common/rtht_common/scheduler.py src/rtht_common/rtht_common/messages.py src/rtht_common/rtht_common/yaml_text.py src/rtht_common/rtht_common/discovery.py src/rtht_common/rtht_common/cdr.py \
	src/rtht_transfer/rtht_transfer/limiter.py \
	src/rtht_numerical/rtht_numerical/substructure.py src/rtht_link/rtht_link/channel.py src/rtht_link/rtht_link/config.py \
	src/rtht_numerical/rtht_numerical/excitation.py src/rtht_rig_sim/rtht_rig_sim/actuator.py \
	src/rtht_rig_sim/rtht_rig_sim/rig.py src/rtht_rig_sim/rtht_rig_sim/specimen.py \
	src/rtht_passivity/rtht_passivity/observer.py src/rtht_transfer/rtht_transfer/compensator.py \
	src/rtht_transfer/rtht_transfer/adaptive.py src/rtht_transfer/rtht_transfer/friction.py \
	src/rtht_transfer/rtht_transfer/inverse_model.py src/rtht_transfer/rtht_transfer/polynomial.py \
	src/rtht_analysis/rtht_analysis/metrics.py src/rtht_analysis/rtht_analysis/identify.py \
	src/rtht_analysis/rtht_analysis/linear.py src/rtht_analysis/rtht_analysis/emulated.py \
	src/rtht_analysis/rtht_analysis/graph.py src/rtht_analysis/rtht_analysis/reference.py \
	src/rtht_analysis/rtht_analysis/calibration.py src/rtht_analysis/rtht_analysis/calibration_targets.py \
	src/rtht_analysis/rtht_analysis/rig_fit.py src/rtht_analysis/rtht_analysis/tune.py \
	src/rtht_analysis/rtht_analysis/compare.py src/rtht_rig_sim/rtht_rig_sim/friction.py \
	src/rtht_rig_sim/rtht_rig_sim/plant.py src/rtht_transfer/rtht_transfer/controller.py \
	src/rtht_analysis/rtht_analysis/benchmark.py \
	src/rtht_view/rtht_view/schema.py src/rtht_view/rtht_view/feed.py src/rtht_view/rtht_view/steering.py \
	src/rtht_view/rtht_view/params.py src/rtht_rig_driver/rtht_rig_driver/plant.py src/rtht_bringup/rtht_bringup/docs.py

lint: $(DEPS)
	$(VENV)/bin/pip install --quiet -r requirements-dev.txt
	$(VENV)/bin/ruff check src tests bench conftest.py
	$(VENV)/bin/mypy --ignore-missing-imports $(CORES)

clean:
	rm -rf build install log runs
