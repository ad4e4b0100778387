"""lubrication"""
