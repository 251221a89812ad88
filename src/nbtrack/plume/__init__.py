"""plume"""
