"""Identification: excitation on the arm and the least-squares fit."""
