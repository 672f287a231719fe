"""Widgets of the ground station: plots, horizon, panels. Each draws from plain numbers."""
