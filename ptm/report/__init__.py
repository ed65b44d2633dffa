"""The generated report: MLflow runs back into the paper's tables, figures and claims."""
