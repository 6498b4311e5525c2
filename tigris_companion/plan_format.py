"""plan.json's format name and version (docs/plan-file.md): planning/plan.py writes them, autopilot/plan_file.py reads them."""

PLAN_FORMAT = "tigris-companion/plan"
PLAN_VERSION = 1
