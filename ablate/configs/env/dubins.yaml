name: dubins
