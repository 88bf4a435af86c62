"""Manipulation planning with fingertip relocations (thesis Chapter 4)."""
