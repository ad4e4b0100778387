"""liner"""
