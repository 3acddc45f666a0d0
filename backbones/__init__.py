"""Generative backbones (flow matching, DDPM, guided variants): arrive with issues #4 and #5."""
