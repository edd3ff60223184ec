#!/bin/sh
# The safety campaign of docs/safety.md (issue 13): every sweep, in the order run.
# Usage: scripts/safety_campaign.sh OUT_DIR [all|paper|rest]   (needs
# UASCOLLAB_PEDESTRIANS for paper-recorded; each sweep resumes if interrupted; the
# results do not depend on the order: "paper" and "rest" may run at the same time).
# Then:
#   python docs/safety_table.py OUT_DIR/*            (the table)
#   python docs/safety_table.py --check OUT_DIR/*    (status against metrics, every run)
set -e
C=${1:?usage: scripts/safety_campaign.sh OUT_DIR [all|paper|rest]}
PART=${2:-all}
S="uascollab sweep --workers ${WORKERS:-2} --no-progress"
D='randint(0,15)'
if [ "$PART" != rest ]; then
$S paper --runs 6000 --vary safety.mode=paper,reachable --out "$C/paper"
fi
[ "$PART" = paper ] && exit 0
$S paper-rule5 --runs 60 --vary safety.rule5_supervisor=off --out "$C/paper-rule5-off"
$S paper-rule5 --runs 500 --vary safety.rule5_supervisor=synthesized --out "$C/paper-rule5-synth"
$S paper-rule5 --runs 2500 --out "$C/paper-rule5"
$S paper-social --runs 1000 --out "$C/paper-social"
$S paper-social --runs 50 --vary safety.mode=paper --out "$C/paper-social-paper"
$S paper-recorded --runs 3080 --vary "humans.0.departure_step=$D" \
   --vary "humans.1.departure_step=$D" --vary "humans.2.departure_step=$D" \
   --vary "humans.3.departure_step=$D" --vary "humans.4.departure_step=$D" \
   --out "$C/paper-recorded"
