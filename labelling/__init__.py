"""Jupyter labelling app for boxes (door/text/sign) and room surfaces."""
