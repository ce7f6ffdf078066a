"""pendular.analysis"""
