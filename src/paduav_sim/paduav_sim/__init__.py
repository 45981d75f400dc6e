"""PADUAV plant simulator: multibody dynamics, sensors, scenario runner and the plant node."""
