"""The world (targets, threats, sensor and threat models) and the runners."""
