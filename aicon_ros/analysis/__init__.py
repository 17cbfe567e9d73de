"""Offline analysis of recorded AICON runs (bags): metrics, bands, figures, re-filtering.

No ROS needed: bags are decoded with the schemas they carry.
"""
