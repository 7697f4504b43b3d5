"""roadside.attacks"""
