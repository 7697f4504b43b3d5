"""roadside.leaderboard"""
