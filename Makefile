# The two commands a user needs, each of which sets itself up on a fresh machine:
#   make sim    run the simulation (sim.launch with the default scenario; SCENARIO=... to choose)
#   make test   install what is missing, build, run every unit and integration test
# and:
#   make bench  benchmark the controller's solver back-ends
#   make campaign  Monte-Carlo safety campaign (CAMPAIGN_ARGS="SPEC --count N --workers W ...")
#   make setup  only install and build
SHELL := /bin/bash
.PHONY: setup test sim bench campaign clean

setup:
	@bash scripts/setup.sh

test: setup
	@bash scripts/run_tests.sh $(PYTEST_ARGS)

sim: setup
	@bash scripts/sim.sh

bench: setup
	@bash scripts/bench.sh

campaign: setup
	@bash scripts/campaign.sh $(CAMPAIGN_ARGS)

clean:
	rm -rf build devel install build_catkin.log
