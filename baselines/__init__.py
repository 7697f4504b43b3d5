"""roadside.baselines"""
