"""Transcriptions: how a problem's continuous objects become NLP variables and expressions.

Never reads files: builds from model objects and plain values.
"""
