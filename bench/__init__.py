"""roadside.bench"""
