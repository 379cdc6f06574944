from trustlab.launch import main

main()
